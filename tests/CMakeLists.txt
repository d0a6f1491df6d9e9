# Unit tests: every tests/test_<name>.cpp is one executable test_<name> (or part of a batch,
# TOPOCOORDS_TESTS_UNITY_BATCH below), and every TEST_CASE in it is its own CTest test
# test_<name>:<case> (catch_discover_tests). Shared oracles live in tests/oracles/.
find_package(Catch2 2.13 REQUIRED)
include(Catch)

# Where the writhe kernels' dispatched copies (topocoords/kernel_target.hpp) are compiled: ALL
# (every test, as a user's build), or KERNEL_TESTS (test_writhe and test_jacobian, which test
# every target; the other tests, their Catch2 runner and their instantiation library are built
# with TOPOCOORDS_NO_KERNEL_DISPATCH and run the build's own copy). The sanitizer preset uses
# KERNEL_TESTS (what the copies cost: docs/performance.md, "CI (.ci/run)").
set(TOPOCOORDS_TESTS_KERNEL_DISPATCH "ALL" CACHE STRING
    "ALL or KERNEL_TESTS: the tests that compile the dispatched writhe kernel copies")
set_property(CACHE TOPOCOORDS_TESTS_KERNEL_DISPATCH PROPERTY STRINGS ALL KERNEL_TESTS)
if(NOT TOPOCOORDS_TESTS_KERNEL_DISPATCH MATCHES "^(ALL|KERNEL_TESTS)$")
  message(FATAL_ERROR "TOPOCOORDS_TESTS_KERNEL_DISPATCH=${TOPOCOORDS_TESTS_KERNEL_DISPATCH}: "
                      "ALL or KERNEL_TESTS")
endif()
set(_tc_kernel_tests test_writhe test_jacobian)
set(_tc_no_dispatch_definitions "")
if(TOPOCOORDS_TESTS_KERNEL_DISPATCH STREQUAL "KERNEL_TESTS")
  set(_tc_no_dispatch_definitions TOPOCOORDS_NO_KERNEL_DISPATCH)
endif()

# Catch2's runner is not code under test: -O1 (after the build type's flags, so it wins) halves
# its compile time (21 s at -O3 with gcc 12, 12 s at -O1), and it is not instrumented by the
# sanitizer preset (clang 14 ASan + UBSan -O1: 38 s; the tests linking it still are). It reads
# the kernel target (catch_main.cpp), so it is built with each dispatch setting its tests use.
function(_tc_add_catch_main target)
  add_library(${target} OBJECT catch_main.cpp)
  target_link_libraries(${target} PUBLIC Catch2::Catch2 topocoords::topocoords)
  target_compile_features(${target} PUBLIC cxx_std_17)
  target_compile_options(${target} PRIVATE -O1 -fno-sanitize=all)
  target_compile_definitions(${target} PUBLIC ${ARGN})
endfunction()
_tc_add_catch_main(topocoords_catch_main)
if(_tc_no_dispatch_definitions)
  _tc_add_catch_main(topocoords_catch_main_no_dispatch ${_tc_no_dispatch_definitions})
endif()
# _tc_link_catch_main(<test>): the runner built with the test's dispatch setting (tests/viewer too).
function(_tc_link_catch_main name)
  if(_tc_no_dispatch_definitions AND NOT name IN_LIST _tc_kernel_tests)
    target_link_libraries(${name} PRIVATE topocoords_catch_main_no_dispatch)
  else()
    target_link_libraries(${name} PRIVATE topocoords_catch_main)
  endif()
endfunction()
# _tc_discover_tests(<test> <prefix> [TEST_SPEC ...] [PROPERTIES ...]): one CTest test
# <prefix><case> per Catch2 case (catch_discover_tests), each run with
# - --warn NoTests, so that a CTest test whose name selects no case fails instead of running
#   nothing and passing (a ';' in a case name splits it in two: CMake's list separator). The
#   runner exits with 1 on any failure and with 77 only for a kernel target the build or the CPU
#   does not have (catch_main.cpp), the per-target registrations' SKIP_RETURN_CODE;
# - --name <prefix> (Catch2's suite name), so that each registration of one executable has its
#   own test list: catch_discover_tests names the list by its spec and extra arguments only, and
#   a second registration with the same ones replaced the first.
function(_tc_discover_tests name prefix)
  catch_discover_tests(${name} TEST_PREFIX "${prefix}" EXTRA_ARGS --warn NoTests --name "${prefix}"
                       ${ARGN})
endfunction()

# Reference arithmetic for the oracles: __float128 through libquadmath where the toolchain has
# it (gcc and clang on x86-64 Linux), else long double.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_LIBRARIES quadmath)
check_cxx_source_compiles("
#include <quadmath.h>
int main() { __float128 x = 2; x = sqrtq(x); return static_cast<int>(atan2q(x, x) > 0 ? 0 : 1); }"
  TOPOCOORDS_HAVE_QUADMATH)
unset(CMAKE_REQUIRED_LIBRARIES)

# Test executables to build at -O0 whatever the build type (appended after its flags, so -O0
# wins): the sanitizer preset lists the AutoDiff-heavy tests, which take longer to compile at
# -O1 under ASan than they take to run at -O0; the long numeric sweeps stay at -O1.
set(TOPOCOORDS_O0_TESTS "" CACHE STRING "test executables built at -O0 (e.g. test_kinematics_tree;test_gli)")

# Tests that use the step or the QP solver link them compiled once (topocoords_add_instantiations,
# with the tests' TOPOCOORDS_ENABLE_ENSURE) instead of compiling them in each file. test_qp_alloc
# stays header-only: it checks the solver's allocations through Eigen's runtime malloc check
# (EIGEN_RUNTIME_NO_MALLOC), which needs the solver compiled in its own translation unit.
set(_tc_instantiated_tests test_step test_step_guard test_step_metric test_step_tasks
    test_interpolate test_keyframe test_loops test_paths test_qp test_qp_degenerate test_qp_ipopt
    test_characters test_drag)
topocoords_add_instantiations(topocoords_test_instantiations SCALARS float double "long double"
                              DEFINITIONS TOPOCOORDS_ENABLE_ENSURE=1 ${_tc_no_dispatch_definitions})

# Adapter tests (test_qp_<solver>.cpp) are built only when their package was found.
set(_tc_adapter_tests test_qp_ipopt)
set(_tc_adapter_targets topocoords::ipopt)

# Test files built together (TOPOCOORDS_TESTS_UNITY_BATCH = N > 1): files with the same build
# settings (instantiation library, -O0, adapter, Eigen's checks) go N at a time, in name order,
# into one executable test_unity_<first file's name less test_>, compiled as one translation
# unit (_tc_write_unity_source): the Eigen and library code they share is instantiated and
# compiled once instead of N times. Each file keeps its CTest prefix (test_step:<case>): the
# cases are listed by Catch2's file-name tags (-# "[#test_step]"). The kernel tests (their
# dispatched copies, their own presets) and test_qp_alloc (its own Eigen settings) stay on their
# own. The release, clang and sanitize presets use N = 4 (docs/performance.md, "Test batches").
set(TOPOCOORDS_TESTS_UNITY_BATCH "1" CACHE STRING
    "test files compiled as one executable and translation unit (1: one executable per file)")
if(NOT TOPOCOORDS_TESTS_UNITY_BATCH MATCHES "^[1-9][0-9]*$")
  message(FATAL_ERROR
          "TOPOCOORDS_TESTS_UNITY_BATCH=${TOPOCOORDS_TESTS_UNITY_BATCH}: a positive integer")
endif()
set(_tc_standalone_tests ${_tc_kernel_tests} test_qp_alloc)

# _tc_write_unity_source(<output> <file>...): one source that first includes what every file's
# prologue includes (its leading comments, #include lines and the #if / #pragma lines around
# them) at global scope, then each file inside its own namespace, where those includes are
# already seen: helpers of the same name in two files do not meet. A file that includes
# anything after its prologue, or whose prologue leaves an #if open, cannot be built this way.
function(_tc_write_unity_source output)
  set(_prologues "")
  set(_bodies "")
  foreach(_src IN LISTS ARGN)
    get_filename_component(_name "${_src}" NAME_WE)
    file(READ "${_src}" _text)
    string(REGEX MATCH "^(([ \t]*(//[^\n]*|#[^\n]*)?\n)*)" _prologue "${_text}")
    string(LENGTH "${_prologue}" _length)
    string(SUBSTRING "${_text}" ${_length} -1 _body)
    string(REGEX MATCHALL "(^|\n)[ \t]*#[ \t]*if" _opens "${_prologue}")
    string(REGEX MATCHALL "(^|\n)[ \t]*#[ \t]*endif" _closes "${_prologue}")
    list(LENGTH _opens _n_opens)
    list(LENGTH _closes _n_closes)
    if(NOT _n_opens EQUAL _n_closes OR _body MATCHES "(^|\n)[ \t]*#[ \t]*include")
      message(FATAL_ERROR "${_src}: TOPOCOORDS_TESTS_UNITY_BATCH needs its includes at the top "
                          "(balanced #if) and none below; or add it to _tc_standalone_tests")
    endif()
    string(APPEND _prologues "#line 1 \"${_src}\"\n${_prologue}\n")
    string(APPEND _bodies "namespace tc_unity_${_name} {\n#include \"${_src}\"\n"
                          "}  // namespace tc_unity_${_name}\n")
  endforeach()
  set(_content "// Generated by tests/CMakeLists.txt (TOPOCOORDS_TESTS_UNITY_BATCH): do not")
  string(APPEND _content " edit.\n")
  string(APPEND _content "${_prologues}#line 1 \"${output}\"\n${_bodies}")
  set(_old "")
  if(EXISTS "${output}")
    file(READ "${output}" _old)
  endif()
  if(NOT _old STREQUAL _content)
    file(WRITE "${output}" "${_content}")
  endif()
  # An include added to a file must reach the generated prologue: edits reconfigure.
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${ARGN})
endfunction()

# _tc_test_settings(<file> <out>): the build settings of a test file, as a key (a batch is
# files with one key) and in <out>_instantiated, <out>_o0, <out>_adapter (the adapter target or
# empty; NOTFOUND when its package is not found: the test is not built).
function(_tc_test_settings src out)
  get_filename_component(_name "${src}" NAME_WE)
  set(_key "")
  set(_instantiated OFF)
  set(_o0 OFF)
  set(_adapter "")
  if(_name IN_LIST _tc_instantiated_tests)
    set(_instantiated ON)
    string(APPEND _key "instantiated_")
  endif()
  if(_name IN_LIST TOPOCOORDS_O0_TESTS)
    set(_o0 ON)
    string(APPEND _key "o0_")
  endif()
  list(FIND _tc_adapter_tests ${_name} _index)
  if(_index GREATER -1)
    list(GET _tc_adapter_targets ${_index} _adapter)
    if(NOT TARGET ${_adapter})
      set(_adapter NOTFOUND)
    endif()
    string(APPEND _key "adapter${_index}_")
  endif()
  # Files that configure Eigen before including it (support/eigen_assert_counter.hpp).
  file(READ "${src}" _text)
  if(_text MATCHES "#include \"support/eigen_assert_counter.hpp\"")
    string(APPEND _key "eigen_checked_")
  endif()
  set(${out} "${_key}files" PARENT_SCOPE)
  set(${out}_instantiated ${_instantiated} PARENT_SCOPE)
  set(${out}_o0 ${_o0} PARENT_SCOPE)
  set(${out}_adapter "${_adapter}" PARENT_SCOPE)
endfunction()

# _tc_add_test(<executable> <file>...): the executable, its settings (_tc_test_settings of the
# first file: a batch shares them) and one CTest test per Catch2 case, under each file's prefix.
function(_tc_add_test exe)
  list(GET ARGN 0 _first)
  _tc_test_settings("${_first}" _settings)
  list(LENGTH ARGN _n_files)
  if(_n_files EQUAL 1)
    add_executable(${exe} "${_first}")
  else()
    set(_unity "${CMAKE_CURRENT_BINARY_DIR}/${exe}.cpp")
    _tc_write_unity_source("${_unity}" ${ARGN})
    add_executable(${exe} "${_unity}")
  endif()
  if(NOT _settings_adapter STREQUAL "")
    target_link_libraries(${exe} PRIVATE ${_settings_adapter})
  endif()
  target_link_libraries(${exe} PRIVATE topocoords::topocoords topocoords_warnings)
  _tc_link_catch_main(${exe})
  target_include_directories(${exe} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  if(_settings_instantiated)
    target_link_libraries(${exe} PRIVATE topocoords_test_instantiations)
  endif()
  if(_settings_o0)
    target_compile_options(${exe} PRIVATE -O0)
  endif()
  if(TOPOCOORDS_HAVE_QUADMATH)
    target_compile_definitions(${exe} PRIVATE TOPOCOORDS_TEST_HAVE_QUADMATH=1)
    target_link_libraries(${exe} PRIVATE quadmath)
  endif()
  # Tests check preconditions through a throwing handler, so keep them on in every build.
  target_compile_definitions(${exe} PRIVATE TOPOCOORDS_ENABLE_ENSURE=1)
  set(_members "")
  foreach(_src IN LISTS ARGN)
    get_filename_component(_member "${_src}" NAME_WE)
    list(APPEND _members ${_member})
    set(_tc_test_executable_${_member} ${exe} PARENT_SCOPE)
    if(_n_files EQUAL 1)
      _tc_discover_tests(${exe} "${_member}:" PROPERTIES TIMEOUT 600)
    else()
      _tc_discover_tests(${exe} "${_member}:" TEST_SPEC "-#" "[#${_member}]" PROPERTIES TIMEOUT 600)
    endif()
  endforeach()
  if(_n_files GREATER 1)
    add_test(NAME ${exe}:cases_in_batch_files
             COMMAND "${CMAKE_COMMAND}" "-DEXE=$<TARGET_FILE:${exe}>" "-DMEMBERS=${_members}"
                     -P "${CMAKE_CURRENT_SOURCE_DIR}/check_unity_batch.cmake")
  endif()
endfunction()

file(GLOB _tc_test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
set(_tc_batch_keys "")
foreach(_src IN LISTS _tc_test_sources)
  get_filename_component(_name "${_src}" NAME_WE)
  _tc_test_settings("${_src}" _key)
  if(_key_adapter STREQUAL "NOTFOUND")
    continue()
  endif()
  if(TOPOCOORDS_TESTS_UNITY_BATCH EQUAL 1 OR _name IN_LIST _tc_standalone_tests)
    _tc_add_test(${_name} "${_src}")
    continue()
  endif()
  list(APPEND _tc_batch_${_key} "${_src}")
  list(APPEND _tc_batch_keys ${_key})
endforeach()
list(REMOVE_DUPLICATES _tc_batch_keys)
foreach(_key IN LISTS _tc_batch_keys)
  set(_files ${_tc_batch_${_key}})
  list(LENGTH _files _n)
  set(_i 0)
  while(_i LESS _n)
    list(SUBLIST _files ${_i} ${TOPOCOORDS_TESTS_UNITY_BATCH} _batch)
    list(GET _batch 0 _first)
    get_filename_component(_exe "${_first}" NAME_WE)
    list(LENGTH _batch _n_batch)
    if(_n_batch GREATER 1)
      string(REGEX REPLACE "^test_" "test_unity_" _exe "${_exe}")
    endif()
    _tc_add_test(${_exe} ${_batch})
    math(EXPR _i "${_i} + ${TOPOCOORDS_TESTS_UNITY_BATCH}")
  endwhile()
endforeach()

# The kernel tests once more with each narrower kernel target forced (topocoords/kernel_target.hpp:
# where the build dispatches, the run above takes the widest target the CPU has). A target the
# build or the CPU does not have makes the runner exit with 77 (tests/catch_main.cpp): skipped.
# Not under the sanitizers, where the "[targets]" test cases run every target (the whole
# executables again would double their longest runs).
string(TOUPPER "${CMAKE_BUILD_TYPE}" _tc_build_type)
set(_tc_flags "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_tc_build_type}}")
if(NOT _tc_flags MATCHES "-fsanitize")
  foreach(_name IN LISTS _tc_kernel_tests)
    if(TARGET ${_name})
      foreach(_target build avx2_fma)
        _tc_discover_tests(${_name} "${_name}[${_target}]:"
                           PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77
                                      ENVIRONMENT TOPOCOORDS_TEST_KERNEL_TARGET=${_target})
      endforeach()
    endif()
  endforeach()
endif()

# Where the build's flags are the x86-64 baseline (no -m / -march; not a sanitizer build, whose
# binary objdump reads for minutes), the AVX code of the dispatched kernel copies must stay in
# their namespaces (tests/check_kernel_isolation.sh).
if(TARGET test_writhe AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CMAKE_OBJDUMP
   AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang"
   AND NOT _tc_flags MATCHES "-m(arch|avx|fma|sse4)|-fsanitize")
  add_test(NAME kernel_targets_isolated
           COMMAND sh "${CMAKE_CURRENT_SOURCE_DIR}/check_kernel_isolation.sh" "${CMAKE_OBJDUMP}"
                   "$<TARGET_FILE:test_writhe>")
endif()

# test_bvh tests the examples' BVH reader (examples/common/bvh.hpp) and the shipped clip; it
# finds the clip through this definition, never through a relative path.
if(_tc_test_executable_test_bvh)
  target_include_directories(${_tc_test_executable_test_bvh} PRIVATE
                             "${PROJECT_SOURCE_DIR}/examples")
  target_compile_definitions(${_tc_test_executable_test_bvh} PRIVATE
    TOPOCOORDS_EXAMPLES_DATA_DIR="${PROJECT_SOURCE_DIR}/examples/data")
endif()

# tools/viewer.html and the sidecar writer of the examples (label "viewer"); the browser test
# only where chromium is found.
add_subdirectory(viewer)
