# idmat_imaging: pixels (sniff, probe, decode, conformance, ICC, resample, encode). No HTTP, no SQL.
pkg_check_modules(ZLIB REQUIRED IMPORTED_TARGET zlib)

add_library(idmat_imaging STATIC)
target_sources(idmat_imaging PRIVATE sniff.c result.c io.c walk.c probe.c decode.c png.c jpeg.c
  webp.c check.c icc.c resample.c derive.c pack.c scan.c)
target_include_directories(idmat_imaging PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_imaging PUBLIC idmat_flags
  PRIVATE PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS PkgConfig::ZLIB m)
