#pragma once
/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320; the zlib/PNG checksum).
/// Crc32("123456789") == 0xCBF43926. Table-driven, no allocation.

#include <cstddef>
#include <cstdint>

namespace tribors {

/// Continues a CRC: Crc32(b, nb, Crc32(a, na)) == Crc32(a+b). Start with crc = 0.
std::uint32_t Crc32(const void* data, std::size_t size, std::uint32_t crc = 0);

}  // namespace tribors
