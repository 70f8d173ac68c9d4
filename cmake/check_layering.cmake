# The layering test: every `#include "module/..."` of every module folder must name a module that
# folder may depend on (docs/architecture.md). CMake links the libraries along the same graph; this
# test also catches a header-only use across a forbidden edge, which the linker cannot see.
# Usage: cmake -DROOT=<source dir> -P cmake/check_layering.cmake
if(NOT ROOT)
  message(FATAL_ERROR "check_layering.cmake: pass -DROOT=<source dir>")
endif()

# module -> the project folders its files may include: itself, the modules it uses, and the
# folders it includes without linking (cmake/module_graph.cmake).
include(${ROOT}/cmake/module_graph.cmake)
foreach(module ${LLANIM_MODULES})
  set(allowed_${module} ${module} ${LLANIM_USES_${module}} ${LLANIM_INCLUDES_${module}})
endforeach()
set(project_folders ${LLANIM_MODULES} apps tests shim fuzz)

set(violations "")
set(checked 0)
foreach(module ${LLANIM_MODULES})
  file(GLOB_RECURSE files ${ROOT}/${module}/*.h ${ROOT}/${module}/*.cpp)
  foreach(file ${files})
    file(STRINGS ${file} lines REGEX "^[ \t]*#[ \t]*include[ \t]+\"[^\"]+\"")
    foreach(line ${lines})
      string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]+\"([^\"/]+)/.*" "\\1" folder "${line}")
      math(EXPR checked "${checked} + 1")
      if(folder STREQUAL line)
        continue()  # no folder in the path: not a project header
      endif()
      list(FIND project_folders ${folder} is_project)
      list(FIND allowed_${module} ${folder} ok)
      if(is_project GREATER -1 AND ok EQUAL -1)
        file(RELATIVE_PATH rel ${ROOT} ${file})
        string(STRIP "${line}" line)
        list(APPEND violations "${rel}: ${line} (${module}/ may include only ${allowed_${module}})")
      endif()
    endforeach()
  endforeach()
endforeach()

if(violations)
  list(LENGTH violations n)
  string(REPLACE ";" "\n  " text "${violations}")
  message(FATAL_ERROR "layering: ${n} include(s) against the module graph:\n  ${text}")
endif()
message(STATUS "layering: ${checked} includes follow the module graph")
