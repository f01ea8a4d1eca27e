// Internal: the radix sort the searches order their points with.
#pragma once

#include <cstdint>
#include <vector>

namespace rivulet {

/// Stable LSD radix sort of 64-bit keys with a 32-bit payload, on the key bits
/// that vary. keys and values have equal length; tmp arrays are scratch. Returns true
/// when the keys were in order already (nothing moved, the tmp arrays untouched).
bool radix_sort(std::vector<uint64_t>& keys, std::vector<uint32_t>& values,
                std::vector<uint64_t>& keys_tmp, std::vector<uint32_t>& values_tmp);

}  // namespace rivulet
