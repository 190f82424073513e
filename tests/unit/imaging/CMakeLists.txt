# imaging/ unit tests: every input is generated at run time by gen.c (libpng, libjpeg, libwebp,
# lcms2); no binary fixtures.
foreach(t probe decode check icc)
  idmat_unit_test(test_imaging_${t} SOURCES test_${t}.c gen.c
    LIBS idmat_imaging PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS
    Threads::Threads)
  # Table rows name only the fields they need; the rest are zero on purpose.
  target_compile_options(test_imaging_${t} PRIVATE -Wno-missing-field-initializers)
endforeach()

# Map-aware resampling and the derivative pipeline (imaging/img_resample.h, img_derive.h).
idmat_unit_test(test_imaging_resample SOURCES test_resample.c gen.c
  LIBS idmat_imaging PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS m)
target_compile_options(test_imaging_resample PRIVATE -Wno-missing-field-initializers)

# Hostile files: decoding costs the pixels and the bytes, not the metadata (peak RSS measured
# in a forked child).
idmat_unit_test(test_imaging_hostile SOURCES test_hostile.c gen.c LABELS hostile
  LIBS idmat_imaging PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS m)
target_compile_options(test_imaging_hostile PRIVATE -Wno-missing-field-initializers)

# Packed derivatives for glTF (imaging/img_pack.h).
idmat_unit_test(test_imaging_pack SOURCES test_pack.c gen.c
  LIBS idmat_imaging PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS m)
target_compile_options(test_imaging_pack PRIVATE -Wno-missing-field-initializers)
