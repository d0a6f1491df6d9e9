# Benchmarks: every bench/bench_<name>.cpp is one Google Benchmark executable bench_<name>.
# They are built with the flags a user's optimised build has (see CMakePresets.json, preset
# "bench": Release, -O3 -march=native); the library itself forces no flag on anyone.
find_package(benchmark 1.7 REQUIRED)

file(GLOB _tc_bench_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
foreach(_src IN LISTS _tc_bench_sources)
  get_filename_component(_name "${_src}" NAME_WE)
  add_executable(${_name} "${_src}")
  target_link_libraries(${_name} PRIVATE topocoords::topocoords topocoords_warnings
                                         topocoords_instantiations benchmark::benchmark)
  # bench_step times the examples' scenes (examples/common/*_scene.hpp)
  target_include_directories(${_name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}/examples")
  target_compile_definitions(${_name} PRIVATE TOPOCOORDS_EXAMPLES_DATA_DIR="${PROJECT_SOURCE_DIR}/examples/data")
endforeach()

# bench_qp reports the Ipopt adapter beside the built-in solver when topocoords::ipopt exists.
if(TARGET topocoords::ipopt AND TARGET bench_qp)
  target_link_libraries(bench_qp PRIVATE topocoords::ipopt)
  target_compile_definitions(bench_qp PRIVATE TOPOCOORDS_BENCH_HAVE_IPOPT=1)
endif()
