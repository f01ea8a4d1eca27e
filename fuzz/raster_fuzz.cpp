// libFuzzer harness: the raster loader (load_raster and raster_info) on ESRI ASCII
// grids and GeoTIFFs held in GDAL's memory file system (/vsimem/).
// Input: byte 0 picks the file name's extension (.asc, .tif, none) and the nodata
// policy; byte 1 the band (1 or 2) and the stride (1..4); byte 2, when its top bit is
// set, a crop window (the next four bytes: col, row, width, height, each 0..15);
// the rest is the file. A UserError is the loader's answer to a bad raster or bad
// settings; anything else (a crash, a sanitizer report, another exception) is a finding.
#include <cpl_vsi.h>
#include <gdal_priv.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "core/gdal_support.h"
#include "rivulet/core.h"
#include "rivulet/terrain.h"

// A TIFF header can claim 65535 bands or a huge strip: GDAL then asks for gigabytes
// (calloc) and answers a failed allocation with an error, which load_raster reports
// as a UserError. Under ASan a failed allocation aborts unless it may return null;
// rivulet's own allocations still fail loudly (std::bad_alloc is not a UserError).
extern "C" const char* __asan_default_options() { return "allocator_may_return_null=1"; }

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // The warnings (NaN heights taken as nodata) are answers, not findings: kept off the log.
  rivulet::set_warning_handler([](const std::string&) {});
  // Register as load_raster does, then keep only the two formats fuzzed here: the
  // other drivers' parsers are GDAL's, not rivulet's.
  rivulet::detail::register_gdal();
  GDALDriverManager* dm = GetGDALDriverManager();
  for (int k = dm->GetDriverCount() - 1; k >= 0; --k) {
    GDALDriver* d = dm->GetDriver(k);
    const char* name = d->GetDescription();
    if (std::strcmp(name, "AAIGrid") != 0 && std::strcmp(name, "GTiff") != 0) {
      dm->DeregisterDriver(d);
      delete d;
    }
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 3) return 0;
  static const char* const kExt[] = {".asc", ".tif", ""};
  rivulet::RasterSettings s;
  s.path = std::string("/vsimem/fuzz") + kExt[data[0] % 3];
  s.nodata = (data[0] & 0x80) ? rivulet::NodataPolicy::hole : rivulet::NodataPolicy::wall;
  s.band = 1 + (data[1] & 1);
  s.stride = 1 + ((data[1] >> 1) & 3);
  size_t head = 3;
  if ((data[2] & 0x80) && size >= 7) {
    for (int q = 0; q < 4; ++q) s.crop[q] = data[3 + q] & 15;
    head = 7;
  }
  // The file, without a copy (GDAL does not take the buffer).
  VSILFILE* f = VSIFileFromMemBuffer(s.path.c_str(), const_cast<GByte*>(data + head),
                                     static_cast<vsi_l_offset>(size - head), FALSE);
  if (!f) __builtin_trap();
  VSIFCloseL(f);
  // A header of a few bytes can declare a raster of 60,000 x 10,000 samples that GDAL
  // serves (as zeros) from a sparse or truncated file. Reading one that large is a
  // matter of memory and time, not of parsing: load_raster refuses what does not fit
  // half the machine's memory (tested in tests/terrain), raster_info scans it whole.
  // GDAL reads a pixel-interleaved strip of every band to serve one (14,849 bands of
  // 59,133 x 3 UInt64 samples: 7 GB). The fuzzer, with 2 GB and 10 s per input, keeps
  // to rasters of up to 2^22 samples in all their bands together.
  CPLPushErrorHandler(CPLQuietErrorHandler);
  GDALDatasetH ds = GDALOpenEx(s.path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr);
  CPLPopErrorHandler();
  if (ds) {
    const long long samples = static_cast<long long>(GDALGetRasterXSize(ds)) * GDALGetRasterYSize(ds) *
                              std::max(1, GDALGetRasterCount(ds));
    GDALClose(ds);
    if (samples > (1LL << 22)) {
      VSIUnlink(s.path.c_str());
      return 0;
    }
  }
  try {
    const rivulet::Heightfield hf = rivulet::load_raster(s);
    (void)hf;
  } catch (const rivulet::UserError&) {
  }
  try {
    const rivulet::RasterInfo info = rivulet::raster_info(s.path);
    (void)info;
  } catch (const rivulet::UserError&) {
  }
  VSIUnlink(s.path.c_str());
  return 0;
}
