# What the CLI and the Python module share beyond running and training: opening a plan or model
# file, inspecting one, counting a plan's synaptic operations on real samples, and comparing a
# lower-precision plan with the f32 one on data; confusion matrices as pictures.
add_library(taxel_tools load_executor.cc inspect.cc synaptic_ops.cc calibration.cc confusion_svg.cc)
target_link_libraries(taxel_tools PUBLIC taxel_executor taxel_compiler taxel_ir nlohmann_json::nlohmann_json
                      PRIVATE taxel_train taxel_data)
