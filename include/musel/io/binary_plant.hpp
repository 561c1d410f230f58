#pragma once
/// The binary plant format (`.mbp`, "musel binary plant"; docs/model-format.md, "Binary
/// plants"): a composed plant as CSR, χ, marking, costs, the event table and optional state
/// names, little-endian, with a versioned header and a CRC-32 (zlib's `crc32`) per section.
///
/// Every section starts at a 64-byte-aligned offset that depends on the counts only
/// (binary_plant_layout), so that a distributed writer places each block of rows without
/// gathering anything, and joins the per-block CRCs with zlib's `crc32_combine`.
///
///     write_binary_plant(plant, "plant.mbp");
///     automaton g = read_binary_plant("plant.mbp");            // whole plant
///     binary_plant_rows r = read_binary_plant_rows("plant.mbp", 0, 1000);  // rows [0, 1000)
#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/automaton/event_table.hpp"
#include "musel/error.hpp"

namespace musel {

/// The sections of a binary plant, in file order.
enum class binary_plant_section : std::uint32_t {
  events = 0,       ///< the plant's name, then each event: controllable flag and name
  alphabet = 1,     ///< u8 × n_events: 1 when the event is in the plant's alphabet
  offsets = 2,      ///< u64 × (n_states + 1): row starts into transitions, global
  transitions = 3,  ///< {u32 event, u32 target} × n_transitions, sorted by event within a row
  costs = 4,        ///< f64 × n_transitions (empty unless the costs flag is set)
  chi = 5,          ///< f64 × n_states, each in [−1, 1]
  marked = 6,       ///< u8 × n_states, 0 or 1
  names = 7,        ///< u64 × (n_states + 1) byte offsets, then the bytes (empty unless flagged)
};
inline constexpr std::size_t binary_plant_sections = 8;
/// "events", "alphabet", ..., "names": how errors and docs name a section.
std::string_view to_string(binary_plant_section s);

/// Fixed facts of the format (docs/model-format.md lists every header field and its offset).
inline constexpr std::array<char, 8> binary_plant_magic = {'M', 'U', 'S', 'E', 'L', 'B', 'P', '\0'};
inline constexpr std::uint32_t binary_plant_version = 1;
/// Stored as a little-endian u32 at byte 12: the bytes 04 03 02 01 on disk.
inline constexpr std::uint32_t binary_plant_endian_marker = 0x01020304u;
inline constexpr std::size_t binary_plant_header_size = 512;
inline constexpr std::size_t binary_plant_alignment = 64;
/// Flag bits of the header.
inline constexpr std::uint64_t binary_plant_has_costs = 1u << 0;
inline constexpr std::uint64_t binary_plant_has_names = 1u << 1;
/// The header's initial state when the plant has none.
inline constexpr std::uint64_t binary_plant_no_initial = ~std::uint64_t{0};

/// The counts the layout depends on, and nothing else.
struct binary_plant_counts {
  std::uint64_t states = 0;
  std::uint64_t transitions = 0;
  std::uint64_t events = 0;
  std::uint64_t event_bytes = 0;  ///< byte size of the events section (encode_binary_plant_events)
  std::uint64_t name_bytes = 0;   ///< total bytes of all state names (without the offsets)
  std::uint64_t flags = 0;        ///< binary_plant_has_costs | binary_plant_has_names
};

/// Where one section lies in the file: `offset` is a multiple of 64 (0 bytes for a section a
/// flag leaves out, at the offset it would have had).
struct binary_plant_extent {
  std::uint64_t offset = 0;
  std::uint64_t size = 0;
};

/// The byte layout of a binary plant, a function of its counts only. The section of kind k is
/// `section[k]`; the file ends at `file_size` (the end of the last section). Padding between
/// sections is zero bytes. Throws model_error when the counts overflow 64-bit sizes or exceed
/// the format (states and events below 2^32 − 1).
///
///     auto l = binary_plant_layout::of(counts);
///     // row r's transitions are at l.section[3].offset + 8 * offsets[r]
struct binary_plant_layout {
  binary_plant_counts counts;
  std::array<binary_plant_extent, binary_plant_sections> section{};
  std::uint64_t file_size = 0;

  static binary_plant_layout of(const binary_plant_counts& counts);
  const binary_plant_extent& operator[](binary_plant_section s) const {
    return section[static_cast<std::size_t>(s)];
  }
  /// Byte offset of transition i (of costs[i]) in the file: what a writer of a block seeks to.
  std::uint64_t transition_offset(std::uint64_t i) const { return section[3].offset + 8 * i; }
  std::uint64_t cost_offset(std::uint64_t i) const { return section[4].offset + 8 * i; }
  /// Byte offset of offsets[s], χ(s), marked(s).
  std::uint64_t row_offset(std::uint64_t s) const { return section[2].offset + 8 * s; }
  std::uint64_t chi_offset(std::uint64_t s) const { return section[5].offset + 8 * s; }
  std::uint64_t marked_offset(std::uint64_t s) const { return section[6].offset + s; }
};

/// The header of a binary plant, decoded. `crc[k]` is zlib's crc32 of section k's bytes (of
/// no bytes, 0, for an empty one).
struct binary_plant_header {
  std::uint32_t version = binary_plant_version;
  binary_plant_layout layout;
  std::uint64_t initial = binary_plant_no_initial;
  std::array<std::uint32_t, binary_plant_sections> crc{};
};

/// The 512 header bytes: magic, version, endianness marker, flags, counts, initial state,
/// the section table (offset, size, CRC-32 each) and, in the last 4 bytes, the CRC-32 of the
/// 508 bytes before them.
std::array<unsigned char, binary_plant_header_size> encode_binary_plant_header(
    const binary_plant_header& h);

/// The bytes of the events section: u32 length and bytes of the plant's name, then per event
/// u8 controllable (0/1), u32 length, name bytes (docs/model-format.md).
std::string encode_binary_plant_events(std::string_view plant_name, const event_table& events);

/// The counts of g as written (event bytes and name bytes included).
binary_plant_counts binary_plant_counts_of(const automaton& g);

/// Writes g as a binary plant, atomically (temporary file in the same folder, then rename, as
/// write_file_atomically), streaming its arrays without building the file in memory. Throws
/// model_error for a plant the format cannot hold (states but no initial state, 2^32 − 1
/// states or more) or on a big-endian host, std::runtime_error on I/O failure.
void write_binary_plant(const automaton& g, const std::filesystem::path& file);

/// What the header and events section of a binary plant say, validated (magic, version,
/// endianness, header CRC, counts, section table against the layout of the counts, the file's
/// size, the events section's CRC and contents).
struct binary_plant_info {
  binary_plant_header header;
  std::string name;                     ///< the plant's name
  event_table_ptr events;               ///< the event table
  std::vector<unsigned char> alphabet;  ///< one flag per event (the alphabet section, checked)
  std::uint64_t file_size = 0;
};

/// Reads and validates the header, the events section and the alphabet of `file`. Throws
/// parse_error "FILE: binary plant: SECTION: what is wrong" (byte offsets in the message).
binary_plant_info read_binary_plant_info(const std::filesystem::path& file);

/// Reads a whole binary plant (one read into memory, on all cores, each section's CRC taken as
/// it is read; the automaton then uses those bytes in place). Every count, offset, size, CRC and
/// index is checked before use: a truncated or corrupted file is a parse_error naming the
/// file, the section and what is wrong (a CRC mismatch names the section), never a crash.
///
///     automaton g = read_binary_plant("chain.mbp");
automaton read_binary_plant(const std::filesystem::path& file);

/// Rows [first, last) of a binary plant, for distributed engines: CSR with offsets rebased
/// to 0 (offsets.size() == last − first + 1) and targets global, the costs of those
/// transitions (empty without the costs flag), χ and marking of those rows. Only the header,
/// the events section, the alphabet and the bytes of these rows are read; their values are
/// checked (targets < n_states, events in the table, sorted rows, χ in [−1, 1], marking 0/1),
/// the CRCs of the big sections are not (they cover whole sections: read_binary_plant checks
/// them). Throws parse_error as read_binary_plant, and for first > last or last > n_states.
struct binary_plant_rows {
  binary_plant_info info;
  std::uint64_t first = 0;
  std::uint64_t last = 0;
  std::vector<std::uint64_t> offsets;
  std::vector<transition> transitions;
  std::vector<double> costs;
  std::vector<double> chi;
  std::vector<unsigned char> marked;
};
binary_plant_rows read_binary_plant_rows(const std::filesystem::path& file, std::uint64_t first,
                                         std::uint64_t last);

/// Parses a binary plant held in memory (`source` names it in errors): what
/// read_binary_plant does after reading the file; for fuzzing and tests.
automaton parse_binary_plant(std::span<const unsigned char> bytes, const std::string& source);

/// True when `file`'s extension is .mbp (any case): how read_model, write_automaton and the
/// CLI dispatch.
bool is_binary_plant_path(const std::filesystem::path& file);

}  // namespace musel
