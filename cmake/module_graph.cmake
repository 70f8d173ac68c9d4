# The module graph (docs/architecture.md), the one place it is written: CMakeLists.txt links each
# module library to the modules listed here, and the layering test (check_layering.cmake) checks
# every #include of a module against the same lists.
set(LLANIM_MODULES core data train infer eval sweep)
# module -> the modules it may use, directly or through another.
set(LLANIM_USES_core "")
set(LLANIM_USES_data core)
set(LLANIM_USES_train core data)
set(LLANIM_USES_infer core data train)
set(LLANIM_USES_eval core data)
set(LLANIM_USES_sweep core data train infer eval)
# Folders a module may include without linking them: core includes the C interface of the
# sentencepiece shim (shim/), a library it loads at run time (docs/platform.md).
set(LLANIM_INCLUDES_core shim)
