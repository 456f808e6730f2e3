# The taxel Python package: the compiled module _taxel (pybind11) and its pure-Python part, laid
# out in <build>/python/taxel so that PYTHONPATH=<build>/python imports it from the build tree.
pybind11_add_module(_taxel MODULE NO_EXTRAS module.cc plan_bindings.cc tools_bindings.cc)
target_link_libraries(_taxel PRIVATE taxel_cli_lib)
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
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider -rs ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES
    TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;TAXEL_CLI=$<TARGET_FILE:taxel>;TAXEL_SOURCE_DIR=${PROJECT_SOURCE_DIR};TAXEL_DEFAULT_SHARED_DIR=${TAXEL_SHARED_DIR}")
endif()
