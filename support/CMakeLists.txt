add_library(taxel_support
  file_io.cc
  npy.cc
  safetensors.cc
  tensor_bytes.cc)
target_include_directories(taxel_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taxel_support PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB)
