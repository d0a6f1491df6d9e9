# Examples: every examples/<name>.cpp is the executable <name>. Each prints a table and, as its
# last line, "RESULT <name> key=value ...". Shared helpers for the examples (CSV frames, SVG)
# live in examples/common/ and are never part of the library.
# planner_baseline needs OMPL: built only when the top level found it (TOPOCOORDS_WITH_OMPL).
file(GLOB _tc_example_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
list(REMOVE_ITEM _tc_example_sources "${CMAKE_CURRENT_SOURCE_DIR}/planner_baseline.cpp")
if(TARGET topocoords_ompl)
  list(APPEND _tc_example_sources "${CMAKE_CURRENT_SOURCE_DIR}/planner_baseline.cpp")
endif()
foreach(_src IN LISTS _tc_example_sources)
  get_filename_component(_name "${_src}" NAME_WE)
  add_executable(${_name} "${_src}")
  target_link_libraries(${_name} PRIVATE topocoords::topocoords topocoords_warnings)
  target_include_directories(${_name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  # Examples that read the shipped captured motion (examples/data/, docs/mocap.md).
  target_compile_definitions(${_name} PRIVATE TOPOCOORDS_EXAMPLES_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  # The step compiled once (docs/integration.md, "Compile time"), except in engine_integration,
  # which builds header-only as an engine including the headers does.
  if(NOT _name STREQUAL "engine_integration")
    target_link_libraries(${_name} PRIVATE topocoords_instantiations)
  endif()
endforeach()

# engine_integration also runs every frame through the Ipopt adapter when it exists.
if(TARGET topocoords::ipopt AND TARGET engine_integration)
  target_link_libraries(engine_integration PRIVATE topocoords::ipopt)
  target_compile_definitions(engine_integration PRIVATE TOPOCOORDS_EXAMPLE_HAVE_IPOPT=1)
endif()

# planner_baseline plans with OMPL (RRT-Connect).
if(TARGET planner_baseline)
  target_link_libraries(planner_baseline PRIVATE topocoords_ompl)
endif()
