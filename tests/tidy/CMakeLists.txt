# clang-tidy on the headers: tidy_headers.cpp is compiled with clang-tidy as the compiler's
# companion (CXX_CLANG_TIDY), so the build fails on any finding (.clang-tidy: WarningsAsErrors).
# The compiler's own pass is -fsyntax-only (an object library whose object nothing uses): the
# unit is never run, so it needs no code.
find_program(TOPOCOORDS_CLANG_TIDY_EXE NAMES clang-tidy-14 clang-tidy REQUIRED)
add_library(tidy_headers OBJECT tidy_headers.cpp)
target_link_libraries(tidy_headers PRIVATE topocoords::topocoords topocoords_warnings)
target_compile_features(tidy_headers PRIVATE cxx_std_17)
target_compile_options(tidy_headers PRIVATE -fsyntax-only)
set_target_properties(tidy_headers PROPERTIES
  CXX_CLANG_TIDY "${TOPOCOORDS_CLANG_TIDY_EXE};--config-file=${PROJECT_SOURCE_DIR}/.clang-tidy")
