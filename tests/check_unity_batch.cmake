# cmake -DEXE=<test executable> -DMEMBERS=<test_a;test_b;...> -P check_unity_batch.cmake
# A batch of test files (TOPOCOORDS_TESTS_UNITY_BATCH) registers its cases by the file-name tags
# of its members: a case defined anywhere else (a header of tests/support, say) would be
# registered under no prefix and never run. Fails unless every case is in a member's file.
set(_tags "")
foreach(_member IN LISTS MEMBERS)
  list(APPEND _tags "[#${_member}]")
endforeach()
string(JOIN "," _spec ${_tags})
execute_process(COMMAND "${EXE}" --list-test-names-only OUTPUT_VARIABLE _all RESULT_VARIABLE _r1)
execute_process(COMMAND "${EXE}" "-#" "${_spec}" --list-test-names-only OUTPUT_VARIABLE _members
                RESULT_VARIABLE _r2)
string(REGEX MATCHALL "[^\n]+" _all "${_all}")
string(REGEX MATCHALL "[^\n]+" _members "${_members}")
list(LENGTH _all _n_all)
list(LENGTH _members _n_members)
message(STATUS "${EXE}: ${_n_all} cases, ${_n_members} in ${MEMBERS}")
if(_n_all EQUAL 0 OR NOT _n_all EQUAL _n_members)
  message(FATAL_ERROR
          "${EXE}: ${_n_all} cases but ${_n_members} in the files of the batch (${MEMBERS})")
endif()
