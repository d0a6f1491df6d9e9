# The viewer's tests (label "viewer"): test_sidecar (the sidecar writer of examples/common, a
# Catch2 test, always built) and viewer_browser (tools/viewer.html in headless Chromium; only
# when chromium and Python 3 are found: -DTOPOCOORDS_CHROMIUM=OFF skips it). docs/viewer.md.
add_executable(test_sidecar test_sidecar.cpp)
target_link_libraries(test_sidecar PRIVATE topocoords::topocoords topocoords_warnings)
_tc_link_catch_main(test_sidecar)
target_include_directories(test_sidecar PRIVATE "${PROJECT_SOURCE_DIR}/examples")
_tc_discover_tests(test_sidecar "test_sidecar:" PROPERTIES LABELS viewer)

find_program(TOPOCOORDS_CHROMIUM NAMES chromium chromium-browser
             DOC "Chromium for the browser test of tools/viewer.html (OFF: no browser test)")
find_package(Python3 COMPONENTS Interpreter)
if(TOPOCOORDS_CHROMIUM AND Python3_Interpreter_FOUND)
  add_test(NAME viewer_browser
           COMMAND Python3::Interpreter "${CMAKE_CURRENT_SOURCE_DIR}/test_viewer.py"
                   --chromium "${TOPOCOORDS_CHROMIUM}"
                   --viewer "${PROJECT_SOURCE_DIR}/tools/viewer.html")
  set_tests_properties(viewer_browser PROPERTIES LABELS viewer TIMEOUT 120)
  message(STATUS "viewer: browser test with ${TOPOCOORDS_CHROMIUM}")
else()
  message(STATUS "viewer: chromium or Python 3 not found, the browser test of tools/viewer.html is not registered")
endif()
