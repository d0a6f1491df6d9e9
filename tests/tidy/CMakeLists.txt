# clang-tidy on the headers: tidy_headers.cpp is compiled with clang-tidy as the compiler's
# companion (CXX_CLANG_TIDY), so the build fails on any finding (.clang-tidy: WarningsAsErrors).
find_program(TOPOCOORDS_CLANG_TIDY_EXE NAMES clang-tidy-14 clang-tidy REQUIRED)
add_executable(tidy_headers tidy_headers.cpp)
target_link_libraries(tidy_headers PRIVATE topocoords::topocoords topocoords_warnings)
target_compile_features(tidy_headers PRIVATE cxx_std_17)
set_target_properties(tidy_headers PROPERTIES
  CXX_CLANG_TIDY "${TOPOCOORDS_CLANG_TIDY_EXE};--config-file=${PROJECT_SOURCE_DIR}/.clang-tidy")
