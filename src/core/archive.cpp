#include "rivulet/archive.h"

namespace rivulet {

uint64_t fnv1a(const void* data, size_t n, uint64_t h) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (size_t k = 0; k < n; ++k) {
    h ^= b[k];
    h *= 1099511628211ull;
  }
  return h;
}

void ArchiveReader::tag(const char* name) {
  part_ = name;
  std::string got;
  const size_t at = at_;
  const uint64_t n = get<uint64_t>();
  if (n > 64 || n > data_.size() - at_) fail("expected the part '" + part_ + "' at byte " + std::to_string(at));
  got.assign(data_.data() + at_, n);
  at_ += n;
  if (got != name) fail("expected the part '" + part_ + "' at byte " + std::to_string(at) + ", found '" + got + "'");
}

void ArchiveReader::fail(const std::string& what) const {
  throw UserError(source_, "damaged or foreign checkpoint (part '" + part_ + "'): " + what);
}

}  // namespace rivulet
