// Internal: VTK XML "appended" binary data (raw encoding, UInt64 block headers), the
// default form of rivulet's .vtp files. Each array's tag names its offset into one
// block after the XML, where it is stored as its byte count then its bytes, little
// endian; VTK's XML readers (ParaView) read it at the speed of the disk.
#pragma once

#include <cstdint>
#include <cstring>
#include <ostream>
#include <string>
#include <vector>

namespace rivulet::detail {

class VtkAppended {
 public:
  /// Writes the DataArray tag of `n` tuples of `comps` values of VTK type `type`
  /// (Float32, UInt8, UInt32, Int32, Int64) to `o` and keeps `bytes` for the block.
  void array(std::ostream& o, const char* type, const char* name, int comps, const void* bytes, size_t size,
             const char* indent = "        ") {
    o << indent << "<DataArray type=\"" << type << "\" Name=\"" << name << "\" NumberOfComponents=\"" << comps
      << "\" format=\"appended\" offset=\"" << data_.size() << "\"/>\n";
    const uint64_t n = size;
    const size_t at = data_.size();
    data_.resize(at + sizeof n + size);
    std::memcpy(&data_[at], &n, sizeof n);
    if (size) std::memcpy(&data_[at + sizeof n], bytes, size);
  }
  template <typename T>
  void array(std::ostream& o, const char* type, const char* name, int comps, const std::vector<T>& v,
             const char* indent = "        ") {
    array(o, type, name, comps, v.data(), v.size() * sizeof(T), indent);
  }
  /// The <AppendedData> element (after </PolyData>, before </VTKFile>).
  void finish(std::ostream& o) const {
    o << "  <AppendedData encoding=\"raw\">\n   _";
    o.write(data_.data(), static_cast<std::streamsize>(data_.size()));
    o << "\n  </AppendedData>\n";
  }

 private:
  std::string data_;
};

}  // namespace rivulet::detail
