idmat_unit_test(test_model_name SOURCES test_name.c LIBS idmat_model)
idmat_unit_test(test_model_entity SOURCES test_entity.c LIBS idmat_model)
idmat_unit_test(test_model_index SOURCES test_index.c LIBS idmat_model)
idmat_unit_test(test_model_patch SOURCES test_patch.c LIBS idmat_model)
# Every allocation made to fail in turn: malloc and friends wrapped at link time.
idmat_unit_test(test_model_oom SOURCES test_oom.c
  LIBS idmat_model "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc" LABELS fault)
idmat_unit_test(test_model_json SOURCES test_json.c LIBS idmat_model m)
idmat_unit_test(test_model_render SOURCES test_render.c LIBS idmat_model)
idmat_unit_test(test_model_gltf SOURCES test_gltf.c LIBS idmat_model m)

# The glTF assets the model makes must pass the Khronos glTF-Validator (tests/tools): a program
# writes them into a fresh directory, the validator checks each (label lint: npm's tools).
find_program(IDMAT_NODE node)
if(NOT IDMAT_NODE)
  set(IDMAT_NODE node)
endif()
add_executable(gltf_write gltf_write.c)
target_link_libraries(gltf_write PRIVATE idmat_flags PkgConfig::CMOCKA idmat_model)
set(IDMAT_GLTF_DIR ${CMAKE_CURRENT_BINARY_DIR}/gltf-assets)
add_test(NAME gltf_validator
  COMMAND sh -c "rm -rf '${IDMAT_GLTF_DIR}' && mkdir -p '${IDMAT_GLTF_DIR}' && \
'$<TARGET_FILE:gltf_write>' '${IDMAT_GLTF_DIR}' && \
'${IDMAT_NODE}' '${PROJECT_SOURCE_DIR}/tests/tools/validate-gltf.mjs' --no-warnings '${IDMAT_GLTF_DIR}'/*.gltf '${IDMAT_GLTF_DIR}'/*.glb")
set_tests_properties(gltf_validator PROPERTIES LABELS lint TIMEOUT 120)
idmat_unit_test(test_model_openconfig SOURCES test_openconfig.c LIBS idmat_model m)
target_compile_definitions(test_model_openconfig PRIVATE
  IDMAT_OC_FIXTURES="${PROJECT_SOURCE_DIR}/tests/data/openconfig")
