// Internal: what the GDAL users (raster reading, PNG writing) share.
#pragma once

#include <cpl_error.h>
#include <gdal_priv.h>

#include <memory>
#include <mutex>
#include <string>

namespace rivulet::detail {

/// GDAL's driver registry is process-wide: register once, from any thread.
inline void register_gdal() {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
}

/// GDAL's error handler stack is per thread: keeps GDAL quiet for the duration of
/// one call, so that its last message is reported through UserError instead.
class QuietGdal {
 public:
  QuietGdal() {
    CPLPushErrorHandler(CPLQuietErrorHandler);
    CPLErrorReset();
  }
  ~QuietGdal() { CPLPopErrorHandler(); }
  QuietGdal(const QuietGdal&) = delete;
  QuietGdal& operator=(const QuietGdal&) = delete;
};

/// " (GDAL: <message>)" when GDAL left a message, else "".
inline std::string gdal_suffix() {
  const char* m = CPLGetLastErrorMsg();
  return (m && *m) ? " (GDAL: " + std::string(m) + ")" : std::string();
}

struct DatasetCloser {
  void operator()(GDALDataset* d) const { GDALClose(GDALDataset::ToHandle(d)); }
};
using DatasetPtr = std::unique_ptr<GDALDataset, DatasetCloser>;

}  // namespace rivulet::detail
