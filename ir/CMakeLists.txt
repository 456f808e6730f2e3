add_library(taxel_ir model_import.cc model_export.cc validate.cc validate_sensor.cc value_shape.cc graph_edit.cc
            defined_ops.cc ops/cheb_conv.cc)
target_link_libraries(taxel_ir PUBLIC taxel_support PRIVATE taxel_schemas)
