# libFuzzer targets (clang only): every tests/fuzz/fuzz_<name>.cpp is one executable
# fuzz_<name>, built with -fsanitize=fuzzer,address,undefined. Seed corpora live in
# tests/fuzz/corpus/<name>/. Configure with -DTOPOCOORDS_BUILD_FUZZERS=ON and clang++-14;
# .ci/run runs each target for a bounded time, tests/fuzz/run.sh does the same locally.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "TOPOCOORDS_BUILD_FUZZERS needs clang (libFuzzer); set CMAKE_CXX_COMPILER=clang++-14")
endif()

file(GLOB _tc_fuzz_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp")
foreach(_src IN LISTS _tc_fuzz_sources)
  get_filename_component(_name "${_src}" NAME_WE)
  add_executable(${_name} "${_src}")
  target_link_libraries(${_name} PRIVATE topocoords::topocoords topocoords_warnings)
  target_include_directories(${_name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/..")
  target_compile_definitions(${_name} PRIVATE TOPOCOORDS_ENABLE_ENSURE=1)
  # -Wno-pass-failed: at -O1 under the sanitizers clang cannot honour the kernels' vectorisation
  # hints, which -Werror would turn into errors.
  target_compile_options(${_name} PRIVATE -g -O1 -Wno-pass-failed -fsanitize=fuzzer,address,undefined
                                          -fno-sanitize-recover=all)
  target_link_options(${_name} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
