configure_file(version.h.in ${PROJECT_BINARY_DIR}/support/version.h @ONLY)

add_library(taxel_support
  file_io.cc
  json_checks.cc
  npy.cc
  safetensors.cc
  tensor_bytes.cc)
# Sources include "layer/header.h" from the source tree (and generated headers from the build
# tree); an installed package has them under include/taxel.
target_include_directories(taxel_support PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/taxel>)
# nlohmann-json is header-only: not part of the installed link interface.
target_link_libraries(taxel_support PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> ZLIB::ZLIB)
