# Writes a C++ source defining `llanim::config::default_yaml()` with the text of IN.
file(READ ${IN} content)
set(delim "LLANIM_EMBED")
file(WRITE ${OUT} "// Generated from ${IN}; do not edit.\n#include <string>\nnamespace llanim::config {\nconst std::string& default_yaml() {\n  static const std::string text = R\"${delim}(${content})${delim}\";\n  return text;\n}\n}  // namespace llanim::config\n")
