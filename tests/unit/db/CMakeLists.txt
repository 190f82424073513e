idmat_unit_test(test_db_open SOURCES test_db_open.c LIBS idmat_db PkgConfig::SQLITE)
target_include_directories(test_db_open PRIVATE ${PROJECT_SOURCE_DIR}/db)
idmat_unit_test(test_blobs SOURCES test_blobs.c LIBS idmat_db PkgConfig::SQLITE Threads::Threads)
target_include_directories(test_blobs PRIVATE ${PROJECT_SOURCE_DIR}/db)
