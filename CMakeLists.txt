cmake_minimum_required(VERSION 3.16)

# The version has one source: include/topocoords/version.hpp.
file(STRINGS "${CMAKE_CURRENT_LIST_DIR}/include/topocoords/version.hpp" _tc_version_lines
     REGEX "^#define TOPOCOORDS_VERSION_(MAJOR|MINOR|PATCH) [0-9]+$")
foreach(_part MAJOR MINOR PATCH)
  string(REGEX REPLACE ".*#define TOPOCOORDS_VERSION_${_part} ([0-9]+).*" "\\1" _tc_${_part}
         "${_tc_version_lines}")
endforeach()

project(topocoords
  VERSION ${_tc_MAJOR}.${_tc_MINOR}.${_tc_PATCH}
  DESCRIPTION "Topology coordinates (Ho & Komura 2009): Gauss linking integrals, writhe matrices and control in topology space"
  LANGUAGES CXX)

# Tests, benchmarks, examples and install default ON only when this is the top-level project:
# pulled in by add_subdirectory / FetchContent it builds nothing and registers no test.
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(_tc_top_level ON)
else()
  set(_tc_top_level OFF)
endif()

option(TOPOCOORDS_BUILD_TESTS "Build the unit tests (Catch2)" ${_tc_top_level})
option(TOPOCOORDS_BUILD_BENCHMARKS "Build the benchmarks (Google Benchmark)" ${_tc_top_level})
option(TOPOCOORDS_BUILD_EXAMPLES "Build the examples" ${_tc_top_level})
option(TOPOCOORDS_INSTALL "Generate the install target" ${_tc_top_level})
option(TOPOCOORDS_WARNINGS_AS_ERRORS "Treat warnings as errors in the project's own targets" OFF)
option(TOPOCOORDS_BUILD_FUZZERS "Build the libFuzzer targets (clang only)" OFF)
option(TOPOCOORDS_CLANG_TIDY "Run clang-tidy on the headers through tests/tidy (clang-tidy-14)" OFF)
# Adapters of third-party QP solvers (include/topocoords/qp/<solver>.hpp): AUTO builds the target
# topocoords::<solver> (and its tests and benchmarks) when the package is found, ON requires it,
# OFF skips it. Nothing is ever downloaded.
set(TOPOCOORDS_WITH_IPOPT AUTO CACHE STRING "Ipopt QP adapter, topocoords::ipopt (AUTO, ON, OFF)")
set_property(CACHE TOPOCOORDS_WITH_IPOPT PROPERTY STRINGS AUTO ON OFF)
# OMPL for the planner_baseline example only (examples/planner_baseline.cpp: RRT-Connect in joint
# space against topology-space synthesis): AUTO builds it when OMPL is found, ON requires OMPL,
# OFF skips it. Never part of the library, never installed.
set(TOPOCOORDS_WITH_OMPL AUTO CACHE STRING "OMPL for the planner_baseline example (AUTO, ON, OFF)")
set_property(CACHE TOPOCOORDS_WITH_OMPL PROPERTY STRINGS AUTO ON OFF)

include(GNUInstallDirs)

if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
endif()

add_library(topocoords INTERFACE)
add_library(topocoords::topocoords ALIAS topocoords)
target_compile_features(topocoords INTERFACE cxx_std_17)
target_include_directories(topocoords INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(topocoords INTERFACE Eigen3::Eigen)

# topocoords::ipopt: the adapter's INTERFACE target, linking Ipopt as found by pkg-config (Debian:
# coinor-libipopt-dev ships ipopt.pc). Its include directories come from an IMPORTED target, so
# they are SYSTEM includes and Ipopt's own warnings never fail a -Werror build.
if(TOPOCOORDS_WITH_IPOPT STREQUAL "AUTO")
  set(_tc_ipopt_mode AUTO)
elseif(TOPOCOORDS_WITH_IPOPT)
  set(_tc_ipopt_mode REQUIRED)
else()
  set(_tc_ipopt_mode OFF)
endif()
if(NOT _tc_ipopt_mode STREQUAL "OFF")
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(TOPOCOORDS_IPOPT QUIET IMPORTED_TARGET ipopt)
  endif()
  if(TOPOCOORDS_IPOPT_FOUND)
    add_library(topocoords_ipopt INTERFACE)
    add_library(topocoords::ipopt ALIAS topocoords_ipopt)
    set_target_properties(topocoords_ipopt PROPERTIES EXPORT_NAME ipopt)
    target_link_libraries(topocoords_ipopt INTERFACE topocoords PkgConfig::TOPOCOORDS_IPOPT)
    message(STATUS "topocoords: Ipopt ${TOPOCOORDS_IPOPT_VERSION} found: target topocoords::ipopt")
  elseif(_tc_ipopt_mode STREQUAL "REQUIRED")
    message(FATAL_ERROR "TOPOCOORDS_WITH_IPOPT=${TOPOCOORDS_WITH_IPOPT} but pkg-config finds no "
                        "ipopt (Debian: apt-get install coinor-libipopt-dev)")
  else()
    message(STATUS "topocoords: Ipopt not found: no topocoords::ipopt, its tests and benchmarks")
  endif()
endif()

# topocoords_ompl: OMPL as found by its CMake config (Debian: libompl-dev, OMPL 1.5.2 at
# /usr/share/ompl/cmake), for the planner_baseline example. An IMPORTED target, so OMPL's and
# Boost's headers are SYSTEM includes and their warnings never fail a -Werror build; only
# OMPL's own include directory and the ones outside the compiler's implicit directories are
# used (Debian's config lists /usr/include, which must not become -isystem), and only libompl
# is linked (its own dependencies come with the shared library).
if(TOPOCOORDS_BUILD_EXAMPLES)
  if(TOPOCOORDS_WITH_OMPL STREQUAL "AUTO")
    set(_tc_ompl_mode AUTO)
  elseif(TOPOCOORDS_WITH_OMPL)
    set(_tc_ompl_mode REQUIRED)
  else()
    set(_tc_ompl_mode OFF)
  endif()
else()
  set(_tc_ompl_mode OFF)
endif()
if(NOT _tc_ompl_mode STREQUAL "OFF")
  find_package(ompl CONFIG QUIET)
  set(_tc_ompl_library "")
  if(OMPL_FOUND OR ompl_FOUND)
    find_library(TOPOCOORDS_OMPL_LIBRARY NAMES ompl HINTS ${OMPL_LIBRARY_DIRS})
    set(_tc_ompl_library "${TOPOCOORDS_OMPL_LIBRARY}")
  endif()
  find_path(TOPOCOORDS_BOOST_INCLUDE_DIR boost/version.hpp HINTS ${OMPL_INCLUDE_DIRS})
  if(_tc_ompl_library AND OMPL_INCLUDE_DIR AND TOPOCOORDS_BOOST_INCLUDE_DIR)
    set(_tc_ompl_includes "")
    foreach(_dir IN LISTS OMPL_INCLUDE_DIR TOPOCOORDS_BOOST_INCLUDE_DIR)
      if(NOT _dir IN_LIST CMAKE_CXX_IMPLICIT_INCLUDE_DIRECTORIES)
        list(APPEND _tc_ompl_includes "${_dir}")
      endif()
    endforeach()
    add_library(topocoords_ompl INTERFACE IMPORTED)
    set_target_properties(topocoords_ompl PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${_tc_ompl_includes}"
      INTERFACE_LINK_LIBRARIES "${_tc_ompl_library}")
    message(STATUS "topocoords: OMPL ${OMPL_VERSION} found: example planner_baseline")
  elseif(_tc_ompl_mode STREQUAL "REQUIRED")
    message(FATAL_ERROR "TOPOCOORDS_WITH_OMPL=${TOPOCOORDS_WITH_OMPL} but OMPL (with the Boost "
                        "headers) is not found (Debian: apt-get install libompl-dev)")
  else()
    message(STATUS "topocoords: OMPL not found: no planner_baseline example")
  endif()
endif()

# Warnings for the project's own targets only (tests, benchmarks, examples); never forced on
# users of the INTERFACE target.
add_library(topocoords_warnings INTERFACE)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(topocoords_warnings INTERFACE
    -Wall -Wextra -Wpedantic -Wconversion -Wshadow
    $<$<BOOL:${TOPOCOORDS_WARNINGS_AS_ERRORS}>:-Werror>)
  # gcc 12 with AVX-512 (-march=native on this hardware) reports false maybe-uninitialized
  # warnings inside Eigen's vectorised reductions and its own avx512fintrin.h.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(topocoords_warnings INTERFACE -Wno-maybe-uninitialized)
    # ... and at -O2 a false "used uninitialized" in avx512fintrin.h's _mm512_undefined_pd
    # (GCC bug 105593, gcc 12.2), inlined into Eigen's AVX-512 ptranspose: the native-o2
    # preset's instantiation library did not build. clang (the sanitizer preset) keeps the check.
    if(CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
      target_compile_options(topocoords_warnings INTERFACE -Wno-uninitialized)
    endif()
  endif()
endif()

# topocoords_add_instantiations(<target> SCALARS <type>... [DEFINITIONS <definition>...]): a
# static library that compiles the step and the built-in QP solver once for each Scalar
# (topocoords/instantiate.hpp, one translation unit per Scalar, built in parallel) with the given
# definitions. A target linking it compiles with TOPOCOORDS_EXTERN_TEMPLATES and none of the
# solve path itself: the project's tests, examples and benchmarks use it (docs/integration.md,
# "Compile time"); the consumers, the fuzzers and clang-tidy build header-only.
function(topocoords_add_instantiations target)
  cmake_parse_arguments(PARSE_ARGV 1 _tc "" "" "SCALARS;DEFINITIONS")
  set(_sources "")
  foreach(_scalar IN LISTS _tc_SCALARS)
    string(REPLACE " " "_" _suffix "${_scalar}")
    set(_path "${CMAKE_CURRENT_BINARY_DIR}/${target}_${_suffix}.cpp")
    file(GENERATE OUTPUT "${_path}" CONTENT
         "#define TOPOCOORDS_INSTANTIATE_SCALAR ${_scalar}\n#include \"topocoords/instantiate.hpp\"\n")
    list(APPEND _sources "${_path}")
  endforeach()
  add_library(${target} STATIC ${_sources})
  target_link_libraries(${target} PUBLIC topocoords::topocoords PRIVATE topocoords_warnings)
  target_compile_definitions(${target} PUBLIC TOPOCOORDS_EXTERN_TEMPLATES ${_tc_DEFINITIONS})
endfunction()
# The examples and benchmarks use the step and the solver in double only.
if(TOPOCOORDS_BUILD_EXAMPLES OR TOPOCOORDS_BUILD_BENCHMARKS)
  topocoords_add_instantiations(topocoords_instantiations SCALARS double)
endif()

if(TOPOCOORDS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TOPOCOORDS_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(TOPOCOORDS_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(TOPOCOORDS_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
# clang-tidy on the headers (preset "tidy"): one translation unit that instantiates them, the
# checks of .clang-tidy, warnings as errors.
if(TOPOCOORDS_CLANG_TIDY)
  add_subdirectory(tests/tidy)
endif()

if(TOPOCOORDS_INSTALL)
  include(CMakePackageConfigHelpers)
  set(_tc_cmake_dir "${CMAKE_INSTALL_DATADIR}/cmake/topocoords")
  install(DIRECTORY include/topocoords DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
  install(TARGETS topocoords EXPORT topocoordsTargets)
  install(EXPORT topocoordsTargets NAMESPACE topocoords:: DESTINATION "${_tc_cmake_dir}")
  if(TARGET topocoords_ipopt)
    # Loaded by topocoordsConfig.cmake only where pkg-config finds ipopt again.
    install(TARGETS topocoords_ipopt EXPORT topocoordsIpoptTargets)
    install(EXPORT topocoordsIpoptTargets NAMESPACE topocoords:: DESTINATION "${_tc_cmake_dir}")
  endif()
  configure_package_config_file(cmake/topocoordsConfig.cmake.in
    "${CMAKE_CURRENT_BINARY_DIR}/topocoordsConfig.cmake"
    INSTALL_DESTINATION "${_tc_cmake_dir}")
  write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/topocoordsConfigVersion.cmake"
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/topocoordsConfig.cmake"
                "${CMAKE_CURRENT_BINARY_DIR}/topocoordsConfigVersion.cmake"
          DESTINATION "${_tc_cmake_dir}")
  install(FILES LICENSE DESTINATION "${CMAKE_INSTALL_DATADIR}/doc/topocoords")
endif()
