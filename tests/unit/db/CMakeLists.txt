idmat_unit_test(test_db_open SOURCES test_db_open.c LIBS idmat_db PkgConfig::SQLITE)
target_include_directories(test_db_open PRIVATE ${PROJECT_SOURCE_DIR}/db)
