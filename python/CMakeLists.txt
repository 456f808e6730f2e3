# The taxel Python package: the compiled module _taxel (pybind11) and its pure-Python part, laid
# out in <build>/python/taxel so that PYTHONPATH=<build>/python imports it from the build tree.
pybind11_add_module(_taxel MODULE NO_EXTRAS module.cc plan_bindings.cc tools_bindings.cc)
target_link_libraries(_taxel PRIVATE taxel_runs taxel_tools)
set(taxel_python_package ${PROJECT_BINARY_DIR}/python/taxel)
set_target_properties(_taxel PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${taxel_python_package})
set(taxel_python_files __init__.py _safetensors.py _taxel.pyi py.typed)
foreach(file IN LISTS taxel_python_files)
  configure_file(taxel/${file} ${taxel_python_package}/${file} COPYONLY)
endforeach()

set(TAXEL_PYTHON_INSTALL_DIR
    ${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages
    CACHE STRING "Where the taxel Python package is installed, relative to the prefix")
install(TARGETS _taxel LIBRARY DESTINATION ${TAXEL_PYTHON_INSTALL_DIR}/taxel COMPONENT python)
list(TRANSFORM taxel_python_files PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/taxel/)
install(FILES ${taxel_python_files} DESTINATION ${TAXEL_PYTHON_INSTALL_DIR}/taxel COMPONENT python)

if(TAXEL_BUILD_TESTS)
  # Two entries: the tests on the shipped models, and those against the reference folder's golden
  # cases, which ctest reports as skipped (with pytest's reason) when that folder is missing.
  set(pytest ${Python3_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider)
  add_test(NAME python_tests
           COMMAND ${pytest} --ignore=${CMAKE_CURRENT_SOURCE_DIR}/tests/test_golden.py ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  add_test(NAME python_reference_tests COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_golden.py)
  set_tests_properties(python_reference_tests PROPERTIES SKIP_REGULAR_EXPRESSION "[0-9]+ skipped")
  set_tests_properties(python_tests python_reference_tests PROPERTIES
    TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;TAXEL_CLI=$<TARGET_FILE:taxel>;TAXEL_SOURCE_DIR=${PROJECT_SOURCE_DIR};TAXEL_DEFAULT_SHARED_DIR=${TAXEL_SHARED_DIR}")
endif()
