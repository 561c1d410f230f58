// The binary plant format (.mbp): layout, header, writer, reader (one read, CRCs on the fly) and
// the row-block reader of distributed engines (docs/model-format.md, "Binary plants").
#include "musel/io/binary_plant.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>
#ifdef MUSEL_WITH_ISAL
#include <isa-l/crc.h>
#endif

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <ostream>
#include <thread>

#include "musel/io/model_file.hpp"
#include "util/memory.hpp"
#include "util/parallel.hpp"

namespace musel {

static_assert(sizeof(transition) == 8 && offsetof(transition, event) == 0 &&
                  offsetof(transition, target) == 4,
              "the transitions section is the in-memory transition layout");

namespace {

constexpr std::array<std::string_view, binary_plant_sections> section_names = {
    "events", "alphabet", "offsets", "transitions", "costs", "chi", "marked", "names"};

// Header field offsets (docs/model-format.md lists them).
constexpr std::size_t at_magic = 0, at_version = 8, at_endian = 12, at_flags = 16, at_states = 24,
                      at_transitions = 32, at_events = 40, at_event_bytes = 48, at_name_bytes = 56,
                      at_initial = 64, at_file_size = 72, at_table = 80, table_entry = 24,
                      at_header_crc = binary_plant_header_size - 4;
constexpr std::uint64_t known_flags = binary_plant_has_costs | binary_plant_has_names;
// Sizes past this are refused before any arithmetic on them can overflow (2^56 bytes).
constexpr std::uint64_t max_bytes = std::uint64_t{1} << 56;

bool little_endian_host() {
  return std::endian::native == std::endian::little;
}

void put32(unsigned char* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
void put64(unsigned char* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
std::uint32_t get32(const unsigned char* p) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
std::uint64_t get64(const unsigned char* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

std::uint64_t align_up(std::uint64_t x) {
  return (x + (binary_plant_alignment - 1)) & ~std::uint64_t{binary_plant_alignment - 1};
}

// The CRC-32 of p[0, n) continued from `crc` (0 to start): ISA-L's where it is built in, else
// zlib's over any length (its length argument is 32-bit).
std::uint32_t crc_continue(std::uint32_t crc, const unsigned char* p, std::uint64_t n) {
#ifdef MUSEL_WITH_ISAL
  return static_cast<std::uint32_t>(crc32_gzip_refl(crc, p, n));
#else
  constexpr std::uint64_t piece = std::uint64_t{1} << 30;
  uLong c = crc;
  while (n > 0) {
    const auto k = static_cast<uInt>(std::min<std::uint64_t>(n, piece));
    c = crc32(c, p, k);
    p += k;
    n -= k;
  }
  return static_cast<std::uint32_t>(c);
#endif
}

// The CRC-32 of a whole section, on both cores for big sections: per-piece CRCs joined with
// crc32_combine.
std::uint32_t crc_of(const unsigned char* data, std::uint64_t size) {
  auto serial = [](const unsigned char* p, std::uint64_t n) { return crc_continue(0, p, n); };
  constexpr std::uint64_t parallel_from = std::uint64_t{64} << 20;
  const unsigned threads = std::max(1u, std::min(4u, std::thread::hardware_concurrency()));
  if (size < parallel_from || threads == 1) return serial(data, size);
  const std::uint64_t part = size / threads;
  std::vector<std::uint32_t> crcs(threads);
  std::vector<std::function<void()>> tasks;
  for (unsigned t = 0; t < threads; ++t) {
    const std::uint64_t begin = t * part, end = t + 1 == threads ? size : begin + part;
    tasks.push_back([&, t, begin, end] { crcs[t] = serial(data + begin, end - begin); });
  }
  detail::run_parallel(std::move(tasks), threads);
  uLong crc = crcs[0];
  for (unsigned t = 1; t < threads; ++t) {
    const std::uint64_t begin = t * part, end = t + 1 == threads ? size : begin + part;
    crc = crc32_combine(crc, crcs[t], static_cast<z_off_t>(end - begin));
  }
  return static_cast<std::uint32_t>(crc);
}

// a + b and a * b, or nullopt past max_bytes.
bool add_ok(std::uint64_t a, std::uint64_t b, std::uint64_t& out) {
  return !__builtin_add_overflow(a, b, &out) && out <= max_bytes;
}
bool mul_ok(std::uint64_t a, std::uint64_t b, std::uint64_t& out) {
  return !__builtin_mul_overflow(a, b, &out) && out <= max_bytes;
}

[[noreturn]] void fail(const std::string& source, std::string_view where, const std::string& what) {
  throw parse_error(diagnostic{source, 0, 0, fmt::format("binary plant: {}: {}", where, what)});
}

std::string section_where(binary_plant_section s) {
  return fmt::format("section '{}'", to_string(s));
}

}  // namespace

std::string_view to_string(binary_plant_section s) {
  const auto i = static_cast<std::size_t>(s);
  return i < section_names.size() ? section_names[i] : std::string_view("unknown");
}

bool is_binary_plant_path(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".mbp";
}

binary_plant_layout binary_plant_layout::of(const binary_plant_counts& c) {
  auto too_large = [&](std::string_view what) {
    return model_error(fmt::format(
        "binary plant: {} too large for the format ({} states, {} transitions, {} events)", what,
        c.states, c.transitions, c.events));
  };
  if (c.states >= no_state) throw too_large("the number of states is");
  if (c.events >= std::numeric_limits<event_id>::max()) throw too_large("the number of events is");
  if ((c.flags & ~known_flags) != 0)
    throw model_error(fmt::format("binary plant: unknown flags {:#x}", c.flags & ~known_flags));
  const bool costs = (c.flags & binary_plant_has_costs) != 0;
  const bool names = (c.flags & binary_plant_has_names) != 0;
  if (!names && c.name_bytes != 0)
    throw model_error("binary plant: name bytes given without the state-names flag");
  std::uint64_t offsets = 0, transitions = 0, chi = 0, name_offsets = 0, names_size = 0;
  if (!mul_ok(c.states + 1, 8, offsets) || !mul_ok(c.transitions, 8, transitions) ||
      !mul_ok(c.states, 8, chi) || !mul_ok(c.states + 1, 8, name_offsets) ||
      !add_ok(name_offsets, c.name_bytes, names_size) || c.event_bytes > max_bytes)
    throw too_large("the sizes are");
  const std::array<std::uint64_t, binary_plant_sections> sizes = {
      c.event_bytes,           c.events, offsets,  transitions,
      costs ? transitions : 0, chi,      c.states, names ? names_size : 0};
  binary_plant_layout l;
  l.counts = c;
  std::uint64_t at = binary_plant_header_size;
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    l.section[k].offset = align_up(at);
    l.section[k].size = sizes[k];
    if (!add_ok(l.section[k].offset, sizes[k], at)) throw too_large("the file is");
  }
  l.file_size = at;
  return l;
}

std::array<unsigned char, binary_plant_header_size> encode_binary_plant_header(
    const binary_plant_header& h) {
  std::array<unsigned char, binary_plant_header_size> b{};
  std::memcpy(b.data() + at_magic, binary_plant_magic.data(), binary_plant_magic.size());
  put32(b.data() + at_version, h.version);
  put32(b.data() + at_endian, binary_plant_endian_marker);
  const binary_plant_counts& c = h.layout.counts;
  put64(b.data() + at_flags, c.flags);
  put64(b.data() + at_states, c.states);
  put64(b.data() + at_transitions, c.transitions);
  put64(b.data() + at_events, c.events);
  put64(b.data() + at_event_bytes, c.event_bytes);
  put64(b.data() + at_name_bytes, c.name_bytes);
  put64(b.data() + at_initial, h.initial);
  put64(b.data() + at_file_size, h.layout.file_size);
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    unsigned char* e = b.data() + at_table + k * table_entry;
    put64(e, h.layout.section[k].offset);
    put64(e + 8, h.layout.section[k].size);
    put32(e + 16, h.crc[k]);
  }
  put32(b.data() + at_header_crc, crc_of(b.data(), at_header_crc));
  return b;
}

std::string encode_binary_plant_events(std::string_view plant_name, const event_table& events) {
  std::string out;
  auto put_string = [&](std::string_view s) {
    if (s.size() >= std::numeric_limits<std::uint32_t>::max())
      throw model_error("binary plant: a name longer than 4 GiB");
    unsigned char len[4];
    put32(len, static_cast<std::uint32_t>(s.size()));
    out.append(reinterpret_cast<const char*>(len), 4);
    out.append(s);
  };
  put_string(plant_name);
  for (event_id e = 0; e < events.size(); ++e) {
    out += static_cast<char>(events.controllable(e) ? 1 : 0);
    put_string(events.name(e));
  }
  return out;
}

binary_plant_counts binary_plant_counts_of(const automaton& g) {
  binary_plant_counts c;
  c.states = g.num_states();
  c.transitions = g.num_transitions();
  c.events = g.events().size();
  c.event_bytes = 4 + g.name().size();
  for (const std::string& e : g.events().names()) c.event_bytes += 5 + e.size();
  c.flags = (g.has_costs() ? binary_plant_has_costs : 0) |
            (g.has_state_names() ? binary_plant_has_names : 0);
  if (g.has_state_names())
    for (state_id s = 0; s < g.num_states(); ++s) c.name_bytes += g.state_name(s).size();
  return c;
}

void write_binary_plant(const automaton& g, const std::filesystem::path& file) {
  if (!little_endian_host())
    throw model_error(fmt::format(
        "cannot write '{}': the binary plant format is little-endian and this host is not",
        file.string()));
  if (g.num_states() > 0 && g.initial() == no_state)
    throw model_error(fmt::format(
        "automaton '{}' has states but no initial state, which a model file cannot express",
        g.name()));
  const binary_plant_layout layout = binary_plant_layout::of(binary_plant_counts_of(g));
  const std::string events = encode_binary_plant_events(g.name(), g.events());
  std::vector<unsigned char> alphabet(g.events().size(), 0);
  for (event_id e : g.alphabet()) alphabet[e] = 1;
  // The names section: byte offsets, then the bytes (built once: it is read twice, for the
  // CRC and for the write).
  std::vector<unsigned char> names;
  if (g.has_state_names()) {
    names.resize(layout[binary_plant_section::names].size);
    std::uint64_t at = 0;
    unsigned char* bytes = names.data() + 8 * (g.num_states() + 1);
    for (state_id s = 0; s < g.num_states(); ++s) {
      put64(names.data() + 8 * s, at);
      const std::string n = g.state_name(s);
      std::memcpy(bytes + at, n.data(), n.size());
      at += n.size();
    }
    put64(names.data() + 8 * g.num_states(), at);
  }
  struct piece {
    const void* data;
    std::uint64_t size;
  };
  const std::array<piece, binary_plant_sections> pieces = {
      piece{events.data(), events.size()},
      piece{alphabet.data(), alphabet.size()},
      piece{g.offsets().data(), g.offsets().size_bytes()},
      piece{g.transitions().data(), g.transitions().size_bytes()},
      piece{g.costs().data(), g.costs().size_bytes()},
      piece{g.chi().data(), g.chi().size_bytes()},
      piece{nullptr, g.num_states()},  // marked: from the automaton, state by state
      piece{names.data(), names.size()}};
  std::vector<unsigned char> marked(g.num_states());
  for (state_id s = 0; s < g.num_states(); ++s) marked[s] = g.marked(s) ? 1 : 0;
  binary_plant_header h;
  h.layout = layout;
  h.initial = g.initial() == no_state ? binary_plant_no_initial : g.initial();
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    const auto* p = static_cast<const unsigned char*>(k == 6 ? marked.data() : pieces[k].data);
    if (pieces[k].size != layout.section[k].size)
      throw std::logic_error("write_binary_plant: a section's size differs from the layout's");
    h.crc[k] = pieces[k].size ? crc_of(p, pieces[k].size) : 0;
  }
  const auto header = encode_binary_plant_header(h);
  write_file_atomically(file, [&](std::ostream& os) {
    const auto out = [&](const void* data, std::uint64_t size) {
      os.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    };
    static constexpr unsigned char zeros[binary_plant_alignment] = {};
    out(header.data(), header.size());
    std::uint64_t at = header.size();
    for (std::size_t k = 0; k < binary_plant_sections; ++k) {
      out(zeros, layout.section[k].offset - at);
      const auto* p = static_cast<const unsigned char*>(k == 6 ? marked.data() : pieces[k].data);
      out(p, pieces[k].size);
      at = layout.section[k].offset + pieces[k].size;
    }
  });
}

namespace {

// A validated view of a binary plant's bytes: header, layout, events and alphabet decoded.
struct plant_view {
  const unsigned char* data = nullptr;
  std::uint64_t size = 0;  // bytes available (the file's size)
  binary_plant_info info;
  const binary_plant_layout& layout() const { return info.header.layout; }
  const unsigned char* at(binary_plant_section s) const { return data + layout()[s].offset; }
};

// The header, the section table, the file's size, padding, and the events and alphabet
// sections (CRC and contents). Big sections are checked by the caller.
plant_view open_view(const unsigned char* data, std::uint64_t size, const std::string& source) {
  plant_view v;
  v.data = data;
  v.size = size;
  if (size < binary_plant_header_size)
    fail(source, "header",
         fmt::format("the file has {} bytes, fewer than the {}-byte header: it is truncated or "
                     "not a binary plant",
                     size, binary_plant_header_size));
  if (std::memcmp(data + at_magic, binary_plant_magic.data(), binary_plant_magic.size()) != 0)
    fail(source, "header",
         "no MUSELBP magic at byte 0: not a binary plant (.mbp files are written by musel "
         "convert, compose -o and generate)");
  const std::uint32_t marker = get32(data + at_endian);
  if (marker == __builtin_bswap32(binary_plant_endian_marker))
    fail(source, "header",
         "written big-endian (endianness marker 01 02 03 04); this reader takes the format's "
         "little-endian files only");
  if (marker != binary_plant_endian_marker)
    fail(source, "header",
         fmt::format("endianness marker {:#010x} at byte {} is neither 0x01020304 "
                     "(little-endian) nor its byte swap: the header is corrupted",
                     marker, at_endian));
  const std::uint32_t version = get32(data + at_version);
  if (version != binary_plant_version)
    fail(source, "header",
         fmt::format("format version {}; this musel reads version {} (docs/model-format.md, "
                     "\"Versions\")",
                     version, binary_plant_version));
  const std::uint32_t stored = get32(data + at_header_crc);
  const std::uint32_t computed = crc_of(data, at_header_crc);
  if (stored != computed)
    fail(source, "header",
         fmt::format("CRC-32 mismatch (stored {:08x}, computed {:08x} over bytes 0..{}): the "
                     "header is corrupted",
                     stored, computed, at_header_crc));

  binary_plant_counts c;
  c.flags = get64(data + at_flags);
  c.states = get64(data + at_states);
  c.transitions = get64(data + at_transitions);
  c.events = get64(data + at_events);
  c.event_bytes = get64(data + at_event_bytes);
  c.name_bytes = get64(data + at_name_bytes);
  if ((c.flags & ~known_flags) != 0)
    fail(source, "header",
         fmt::format("unknown flags {:#x} (this musel knows costs 0x1 and state names 0x2)",
                     c.flags & ~known_flags));
  binary_plant_header& h = v.info.header;
  h.version = version;
  try {
    h.layout = binary_plant_layout::of(c);
  } catch (const model_error& e) {
    fail(source, "header", std::string(e.what()).substr(std::string_view("binary plant: ").size()));
  }
  h.initial = get64(data + at_initial);
  if (h.initial != binary_plant_no_initial && h.initial >= c.states)
    fail(source, "header",
         fmt::format("initial state {} out of range ({} states)", h.initial, c.states));
  if (h.initial == binary_plant_no_initial && c.states > 0)
    fail(source, "header", fmt::format("no initial state among {} states", c.states));
  const binary_plant_layout& l = h.layout;
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    const unsigned char* e = data + at_table + k * table_entry;
    const std::uint64_t offset = get64(e), bytes = get64(e + 8);
    if (offset != l.section[k].offset || bytes != l.section[k].size)
      fail(source, "header",
           fmt::format("section table: '{}' at byte {} with {} bytes, the counts give byte {} "
                       "with {} bytes",
                       section_names[k], offset, bytes, l.section[k].offset, l.section[k].size));
    h.crc[k] = get32(e + 16);
    if (get32(e + 20) != 0)
      fail(source, "header",
           fmt::format("section table: reserved bytes of '{}' are not zero", section_names[k]));
  }
  for (std::size_t i = at_table + binary_plant_sections * table_entry; i < at_header_crc; ++i)
    if (data[i] != 0) fail(source, "header", fmt::format("reserved byte {} is not zero", i));
  const std::uint64_t declared = get64(data + at_file_size);
  if (declared != l.file_size)
    fail(source, "header",
         fmt::format("file size field {} differs from the {} bytes the counts give", declared,
                     l.file_size));
  if (size < l.file_size) {
    std::size_t cut = 0;  // the first section that does not end inside the file
    while (cut + 1 < binary_plant_sections && l.section[cut].offset + l.section[cut].size <= size)
      ++cut;
    fail(source, section_where(static_cast<binary_plant_section>(cut)),
         fmt::format("truncated: the file has {} bytes, the header gives {} (section '{}' is "
                     "bytes {}..{})",
                     size, l.file_size, section_names[cut], l.section[cut].offset,
                     l.section[cut].offset + l.section[cut].size));
  }
  if (size > l.file_size)
    fail(source, "end of file",
         fmt::format("{} bytes after the last section (the header gives {} bytes in all)",
                     size - l.file_size, l.file_size));
  std::uint64_t end = binary_plant_header_size;
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    for (std::uint64_t i = end; i < l.section[k].offset; ++i)
      if (data[i] != 0)
        fail(source, section_where(static_cast<binary_plant_section>(k)),
             fmt::format("padding byte {} before the section is not zero", i));
    end = l.section[k].offset + l.section[k].size;
  }
  v.info.file_size = l.file_size;

  // The events section: its CRC, then its contents.
  auto check_crc = [&](binary_plant_section s) {
    const binary_plant_extent& x = l[s];
    const std::uint32_t want = h.crc[static_cast<std::size_t>(s)];
    const std::uint32_t got = x.size ? crc_of(data + x.offset, x.size) : 0;
    if (want != got)
      fail(source, section_where(s),
           fmt::format("CRC-32 mismatch (stored {:08x}, computed {:08x} over bytes {}..{}): the "
                       "section is corrupted",
                       want, got, x.offset, x.offset + x.size));
  };
  check_crc(binary_plant_section::events);
  check_crc(binary_plant_section::alphabet);
  const unsigned char* p = data + l[binary_plant_section::events].offset;
  const std::uint64_t n_bytes = l[binary_plant_section::events].size;
  std::uint64_t pos = 0;
  const std::string where = section_where(binary_plant_section::events);
  auto take_string = [&](std::string_view what) {
    if (n_bytes - pos < 4)
      fail(source, where,
           fmt::format("{} runs past the section's end (byte {} of {})", what, pos, n_bytes));
    const std::uint32_t len = get32(p + pos);
    pos += 4;
    if (n_bytes - pos < len)
      fail(source, where,
           fmt::format("{} of {} bytes runs past the section's end (byte {} of {})", what, len, pos,
                       n_bytes));
    std::string s(reinterpret_cast<const char*>(p + pos), len);
    pos += len;
    return s;
  };
  v.info.name = take_string("the plant's name");
  auto events = std::make_shared<event_table>();
  for (std::uint64_t e = 0; e < c.events; ++e) {
    if (pos >= n_bytes)
      fail(source, where,
           fmt::format("event {} runs past the section's end (byte {} of {})", e, pos, n_bytes));
    const unsigned char flag = p[pos++];
    if (flag > 1)
      fail(source, where, fmt::format("event {}: controllable flag {} is not 0 or 1", e, flag));
    std::string name = take_string(fmt::format("event {}'s name", e));
    if (name.empty()) fail(source, where, fmt::format("event {} has an empty name", e));
    if (events->find(name))
      fail(source, where,
           fmt::format("event {}: the name {} is already event {}", e, quote_for_message(name),
                       *events->find(name)));
    events->add(name, flag != 0);
  }
  if (pos != n_bytes)
    fail(source, where, fmt::format("{} bytes left after the last event", n_bytes - pos));
  v.info.events = std::move(events);
  const unsigned char* a = data + l[binary_plant_section::alphabet].offset;
  v.info.alphabet.assign(a, a + c.events);
  for (std::uint64_t e = 0; e < c.events; ++e)
    if (a[e] > 1)
      fail(source, section_where(binary_plant_section::alphabet),
           fmt::format("event {}: flag {} is not 0 or 1", e, a[e]));
  return v;
}

// A file's bytes in memory, unmapped on destruction: either a read-only mapping of the file
// (map_file) or anonymous memory it was read into (load_file).
struct mapping {
  void* base = MAP_FAILED;
  std::uint64_t size = 0;    // the file's bytes
  std::uint64_t mapped = 0;  // bytes to unmap
  mapping() = default;
  mapping(const mapping&) = delete;
  mapping& operator=(const mapping&) = delete;
  ~mapping() {
    if (base != MAP_FAILED && mapped > 0) ::munmap(base, mapped);
  }
  const unsigned char* bytes() const {
    return size ? static_cast<const unsigned char*>(base) : nullptr;
  }
};

// Opens `file` for reading, with the errors of the other readers for a missing file, a folder
// or a device; a pipe cannot be read this way. Returns the descriptor and the file's size.
struct open_file {
  int fd = -1;
  std::uint64_t size = 0;
  open_file(const std::filesystem::path& file) {
    const std::string source = file.string();
    auto fail_open = [&](const std::string& message) -> void {
      if (fd >= 0) ::close(fd);
      throw parse_error(diagnostic{source, 0, 0, message});
    };
    fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) fail_open(fmt::format("cannot open the binary plant: {}", std::strerror(errno)));
    struct stat st {};
    if (::fstat(fd, &st) != 0)
      fail_open(fmt::format("cannot read the binary plant: {}", std::strerror(errno)));
    if (S_ISDIR(st.st_mode)) fail_open("is a folder, not a binary plant");
    if (!S_ISREG(st.st_mode))
      fail_open(
          "is not a regular file: a binary plant is read by its offsets, so it cannot come from "
          "a pipe or a device");
    size = static_cast<std::uint64_t>(st.st_size);
  }
  open_file(const open_file&) = delete;
  open_file& operator=(const open_file&) = delete;
  ~open_file() { ::close(fd); }
};

// Maps `file` read-only, for the readers that touch a part of it (the info, a block of rows).
std::unique_ptr<mapping> map_file(const std::filesystem::path& file) {
  const open_file f(file);
  auto m = std::make_unique<mapping>();
  if (f.size == 0) return m;
  m->base = ::mmap(nullptr, f.size, PROT_READ, MAP_PRIVATE, f.fd, 0);
  if (m->base == MAP_FAILED)
    throw parse_error(diagnostic{
        file.string(), 0, 0, fmt::format("cannot map the binary plant: {}", std::strerror(errno))});
  m->size = m->mapped = f.size;
  return m;
}

// The whole file read into fresh memory (huge pages where the kernel has them), on the
// machine's cores, each CRC computed on the piece just read while it is still in cache.
// Why not a mapping (bench/README.md, "binary plants"): the first pass over a freshly mapped
// file's 4 KiB pages ran at 2-3 GB/s on the benchmark machine, a copy out of the page cache at
// 7-8 GB/s a core, and a file that another process truncates while it is mapped kills the
// reader with SIGBUS, where a read sees a short file and says so.
struct loaded_file {
  std::shared_ptr<const mapping> bytes;
  // CRC-32 of each section as the file's own table places it (clamped to the file), valid for
  // the layout once open_view has checked the table against the counts.
  std::array<std::uint32_t, binary_plant_sections> crc{};
};

loaded_file load_file(const std::filesystem::path& file) {
  const std::string source = file.string();
  const open_file f(file);
  auto m = std::make_shared<mapping>();
  loaded_file out;
  if (f.size == 0) {
    out.bytes = std::move(m);
    return out;
  }
  constexpr std::uint64_t huge = std::uint64_t{2} << 20;
  const std::uint64_t mapped = (f.size + huge - 1) & ~(huge - 1);
  m->base = ::mmap(nullptr, mapped, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (m->base == MAP_FAILED)
    throw parse_error(
        diagnostic{source, 0, 0,
                   fmt::format("cannot allocate {} bytes to read the binary plant: {}", f.size,
                               std::strerror(errno))});
  m->mapped = mapped;
  m->size = f.size;
  detail::advise_huge_pages(m->base, mapped);
  auto* data = static_cast<unsigned char*>(m->base);

  // Reads [lo, hi) of the file into data + lo; false if the file ended first.
  std::atomic<int> read_errno{0};
  auto read_range = [&](std::uint64_t lo, std::uint64_t hi) {
    while (lo < hi) {
      const ssize_t got = ::pread(f.fd, data + lo, hi - lo, static_cast<off_t>(lo));
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0) {
        read_errno = got < 0 ? errno : -1;
        return false;
      }
      lo += static_cast<std::uint64_t>(got);
    }
    return true;
  };
  // The header first: its section table says where the CRCs' pieces start and end.
  const std::uint64_t head = std::min<std::uint64_t>(f.size, binary_plant_header_size);
  std::array<std::pair<std::uint64_t, std::uint64_t>, binary_plant_sections> extent{};
  if (read_range(0, head) && head == binary_plant_header_size)
    for (std::size_t k = 0; k < binary_plant_sections; ++k) {
      const unsigned char* e = data + at_table + k * table_entry;
      const std::uint64_t lo = std::min(get64(e), f.size);
      extent[k] = {lo, lo + std::min(get64(e + 8), f.size - lo)};
    }
  // The rest in pieces of 1 MiB, each thread a contiguous range, each section's CRC continued
  // piece by piece within a range and the ranges' CRCs joined in order.
  constexpr std::uint64_t piece = std::uint64_t{1} << 20;
  const unsigned threads = f.size - head < (std::uint64_t{64} << 20)
                               ? 1u
                               : std::max(1u, std::min(4u, std::thread::hardware_concurrency()));
  struct partial {
    std::uint32_t crc = 0;
    std::uint64_t bytes = 0;
  };
  std::vector<std::array<partial, binary_plant_sections>> parts(threads);
  std::vector<std::function<void()>> tasks;
  const std::uint64_t span = (f.size - head + threads - 1) / threads;
  for (unsigned t = 0; t < threads; ++t)
    tasks.push_back([&, t] {
      const std::uint64_t lo = std::min(f.size, head + t * span), hi = std::min(f.size, lo + span);
      for (std::uint64_t at = lo; at < hi; at += piece) {
        const std::uint64_t end = std::min(hi, at + piece);
        if (!read_range(at, end)) return;
        for (std::size_t k = 0; k < binary_plant_sections; ++k) {
          const std::uint64_t a = std::max(at, extent[k].first),
                              b = std::min(end, extent[k].second);
          if (a >= b) continue;
          parts[t][k].crc = crc_continue(parts[t][k].crc, data + a, b - a);
          parts[t][k].bytes += b - a;
        }
      }
    });
  detail::run_parallel(std::move(tasks), threads);
  if (read_errno != 0)
    throw parse_error(diagnostic{
        source, 0, 0,
        read_errno > 0
            ? fmt::format("cannot read the binary plant: {}", std::strerror(read_errno))
            : fmt::format("the file ended before its {} bytes were read: it was truncated "
                          "while it was being read",
                          f.size)});
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    uLong crc = parts[0][k].crc;
    for (unsigned t = 1; t < threads; ++t)
      crc = crc32_combine(crc, parts[t][k].crc, static_cast<z_off_t>(parts[t][k].bytes));
    out.crc[k] = static_cast<std::uint32_t>(crc);
  }
  out.bytes = std::move(m);
  return out;
}

// Checks rows [first, last) of the CSR arrays: monotone offsets within the transitions,
// events in the table and the alphabet, sorted rows, targets in range.
void check_rows(const plant_view& v, const std::uint64_t* offsets, const transition* tr,
                std::uint64_t first, std::uint64_t last, std::uint64_t base,
                const std::string& source) {
  const binary_plant_counts& c = v.layout().counts;
  const std::string where_o = section_where(binary_plant_section::offsets);
  const std::string where_t = section_where(binary_plant_section::transitions);
  const unsigned char* alphabet = v.info.alphabet.data();
  for (std::uint64_t s = first; s < last; ++s) {
    const std::uint64_t b = offsets[s - first], e = offsets[s - first + 1];
    if (e < b || e > c.transitions)
      fail(source, where_o,
           fmt::format("state {}: row [{}, {}) is not within the {} transitions", s, b, e,
                       c.transitions));
    std::uint32_t previous = 0;
    for (std::uint64_t i = b; i < e; ++i) {
      const transition& t = tr[i - base];
      if (t.event >= c.events || !alphabet[t.event])
        fail(source, where_t,
             fmt::format("transition {} (state {}): event {} is {}", i, s, t.event,
                         t.event >= c.events ? fmt::format("not among the {} events", c.events)
                                             : std::string("not in the alphabet")));
      if (t.target >= c.states)
        fail(source, where_t,
             fmt::format("transition {} (state {}): target {} out of range ({} states)", i, s,
                         t.target, c.states));
      if (i > b && t.event <= previous)
        fail(source, where_t,
             fmt::format("state {}: events not strictly increasing at transition {} (event {} "
                         "after {})",
                         s, i, t.event, previous));
      previous = t.event;
    }
  }
}

constexpr std::uint64_t exponent_bits = 0x7ff0000000000000ULL;

void check_values(const double* chi, const unsigned char* marked, const double* costs,
                  std::uint64_t n, std::uint64_t m, std::uint64_t first_state,
                  std::uint64_t first_transition, const std::string& source) {
  for (std::uint64_t s = 0; s < n; ++s) {
    if (!(chi[s] >= -1.0 && chi[s] <= 1.0))
      fail(source, section_where(binary_plant_section::chi),
           fmt::format("state {}: chi {} is outside [-1, 1]", first_state + s, chi[s]));
    if (marked[s] > 1)
      fail(source, section_where(binary_plant_section::marked),
           fmt::format("state {}: flag {} is not 0 or 1", first_state + s, marked[s]));
  }
  if (!costs) return;
  // A branch-free pass first (the exponent bits of every cost; it vectorises and runs at memory
  // speed), the located one only when it finds a NaN or an infinity.
  std::uint64_t all = 0;
  for (std::uint64_t i = 0; i < m; ++i)
    all |= (std::bit_cast<std::uint64_t>(costs[i]) & exponent_bits) == exponent_bits;
  if (all)
    for (std::uint64_t i = 0; i < m; ++i)
      if (!std::isfinite(costs[i]))
        fail(source, section_where(binary_plant_section::costs),
             fmt::format("transition {}: cost {} is not a finite number", first_transition + i,
                         costs[i]));
}

// The array of `count` T at p, copied once: reserved first so that its pages can be huge ones
// (the copy then faults 2 MiB at a time), then filled by one memmove.
template <class T>
std::vector<T> copy_array(const unsigned char* p, std::uint64_t count) {
  std::vector<T> out;
  detail::reserve_huge_pages(out, count);
  if (reinterpret_cast<std::uintptr_t>(p) % alignof(T) == 0) {
    const T* typed = reinterpret_cast<const T*>(p);
    out.insert(out.end(), typed, typed + count);
  } else {  // an unaligned buffer (parse_binary_plant of arbitrary bytes)
    out.resize(count);
    if (count) std::memcpy(out.data(), p, count * sizeof(T));
  }
  return out;
}

// `check(lo, hi)` over the ranges, on the machine's cores; run_parallel rethrows the first
// range's error, so the error is the first in order, as a serial pass would give.
template <class Check>
void check_in_parallel(const std::vector<std::size_t>& bounds, const Check& check) {
  std::vector<std::function<void()>> tasks;
  for (std::size_t k = 0; k + 1 < bounds.size(); ++k)
    tasks.emplace_back([&, k] { check(bounds[k], bounds[k + 1]); });
  detail::run_parallel(std::move(tasks), tasks.size());
}

// `known`: the sections' CRCs computed as the file was read (load_file), else computed here.
void check_all_crcs(const plant_view& v, const std::string& source,
                    const std::array<std::uint32_t, binary_plant_sections>* known = nullptr) {
  const binary_plant_layout& l = v.layout();
  // Every CRC first: a corrupted file is named as such, not by whatever value it broke.
  for (std::size_t k = 2; k < binary_plant_sections; ++k) {
    const auto s = static_cast<binary_plant_section>(k);
    const binary_plant_extent& x = l.section[k];
    const std::uint32_t want = v.info.header.crc[k];
    const std::uint32_t got = !x.size ? 0 : known ? (*known)[k] : crc_of(v.data + x.offset, x.size);
    if (want != got)
      fail(source, section_where(s),
           fmt::format("CRC-32 mismatch (stored {:08x}, computed {:08x} over bytes {}..{}): "
                       "the section is corrupted",
                       want, got, x.offset, x.offset + x.size));
  }
}

void check_offset_ends(const std::uint64_t* offsets, const binary_plant_counts& c,
                       const std::string& source) {
  if (offsets[0] != 0 || offsets[c.states] != c.transitions)
    fail(source, section_where(binary_plant_section::offsets),
         fmt::format("offsets run from {} to {}, not from 0 to the {} transitions", offsets[0],
                     offsets[c.states], c.transitions));
}

std::vector<std::string> read_names(const plant_view& v, const std::string& source) {
  const binary_plant_counts& c = v.layout().counts;
  std::vector<std::string> names;
  if (!(c.flags & binary_plant_has_names)) return names;
  const unsigned char* s = v.at(binary_plant_section::names);
  const unsigned char* bytes = s + 8 * (c.states + 1);
  const std::string where = section_where(binary_plant_section::names);
  if (get64(s) != 0 || get64(s + 8 * c.states) != c.name_bytes)
    fail(source, where,
         fmt::format("name offsets run from {} to {}, not from 0 to the {} name bytes", get64(s),
                     get64(s + 8 * c.states), c.name_bytes));
  names.resize(c.states);
  for (std::uint64_t q = 0; q < c.states; ++q) {
    const std::uint64_t b = get64(s + 8 * q), e = get64(s + 8 * (q + 1));
    if (e < b || e > c.name_bytes)
      fail(source, where,
           fmt::format("state {}: name bytes [{}, {}) are not within the {} name bytes", q, b, e,
                       c.name_bytes));
    names[q].assign(reinterpret_cast<const char*>(bytes + b), e - b);
  }
  return names;
}

state_id initial_of(const plant_view& v) {
  return v.info.header.initial == binary_plant_no_initial
             ? no_state
             : static_cast<state_id>(v.info.header.initial);
}

// Bytes of unknown alignment (parse_binary_plant): every array copied into the automaton.
automaton copy_view(const plant_view& v, const std::string& source) {
  const binary_plant_counts& c = v.layout().counts;
  check_all_crcs(v, source);
  automaton::parts p;
  p.name = v.info.name;
  p.events = v.info.events;
  p.alphabet = v.info.alphabet;
  p.offsets = copy_array<std::uint64_t>(v.at(binary_plant_section::offsets), c.states + 1);
  check_offset_ends(p.offsets.data(), c, source);
  p.transitions = copy_array<transition>(v.at(binary_plant_section::transitions), c.transitions);
  check_rows(v, p.offsets.data(), p.transitions.data(), 0, c.states, 0, source);
  if (c.flags & binary_plant_has_costs)
    p.costs = copy_array<double>(v.at(binary_plant_section::costs), c.transitions);
  p.chi = copy_array<double>(v.at(binary_plant_section::chi), c.states);
  p.marked = copy_array<unsigned char>(v.at(binary_plant_section::marked), c.states);
  check_values(p.chi.data(), p.marked.data(), p.costs.empty() ? nullptr : p.costs.data(), c.states,
               c.transitions, 0, 0, source);
  p.names = read_names(v, source);
  p.initial = initial_of(v);
  try {
    return automaton::from_parts(std::move(p));
  } catch (const model_error& e) {
    fail(source, "contents", e.what());
  }
}

// A mapped file (sections 64-byte aligned in page-aligned memory): the automaton reads the
// mapping in place (automaton::from_borrowed), so opening a plant costs the CRCs and one
// check of the rows, both on all cores, and no copy or fresh memory (bench/README.md,
// "binary plants"). Errors are the same, in the same order, as copy_view's.
automaton borrow_view(const plant_view& v, std::shared_ptr<const void> owner,
                      const std::string& source,
                      const std::array<std::uint32_t, binary_plant_sections>* known_crcs) {
  const binary_plant_counts& c = v.layout().counts;
  check_all_crcs(v, source, known_crcs);
  const auto* offsets = reinterpret_cast<const std::uint64_t*>(v.at(binary_plant_section::offsets));
  const auto* trans = reinterpret_cast<const transition*>(v.at(binary_plant_section::transitions));
  const auto* costs = (c.flags & binary_plant_has_costs)
                          ? reinterpret_cast<const double*>(v.at(binary_plant_section::costs))
                          : nullptr;
  const auto* chi = reinterpret_cast<const double*>(v.at(binary_plant_section::chi));
  const unsigned char* marked = v.at(binary_plant_section::marked);
  check_offset_ends(offsets, c, source);

  automaton::borrowed_parts p;
  p.name = v.info.name;
  p.events = v.info.events;
  p.alphabet = v.info.alphabet;
  p.offsets = {offsets, c.states + 1};
  p.transitions = {trans, c.transitions};
  if (costs) p.costs = {costs, c.transitions};
  p.chi = {chi, c.states};
  p.marked = {marked, c.states};
  p.initial = initial_of(v);
  p.owner = std::move(owner);
  const auto rows = detail::entry_balanced_ranges(
      {offsets, c.states + 1}, std::max(1u, std::min(8u, std::thread::hardware_concurrency())));
  // from_borrowed checks the rows on all cores; only when it finds a fault, or an event outside
  // the file's alphabet, does the located check run, to name the row and the reason.
  std::optional<automaton> g;
  std::string fault;
  try {
    g = automaton::from_borrowed(p);
  } catch (const model_error& e) {
    fault = e.what();
  }
  for (event_id e = 0; g && fault.empty() && e < c.events; ++e)
    if (g->in_alphabet(e) != (v.info.alphabet[e] != 0)) fault = "an event outside the alphabet";
  if (!fault.empty()) {
    check_in_parallel(rows, [&](std::uint64_t lo, std::uint64_t hi) {
      check_rows(v, offsets + lo, trans, lo, hi, 0, source);
    });
    fail(source, "contents", fault);
  }
  check_in_parallel(rows, [&](std::uint64_t lo, std::uint64_t hi) {
    check_values(chi + lo, marked + lo, nullptr, hi - lo, 0, lo, 0, source);
  });
  check_in_parallel(rows, [&](std::uint64_t lo, std::uint64_t hi) {
    if (costs)
      check_values(chi, marked, costs + offsets[lo], 0, offsets[hi] - offsets[lo], 0, offsets[lo],
                   source);
  });
  if (c.flags & binary_plant_has_names) g->set_state_names(read_names(v, source));
  return std::move(*g);
}

}  // namespace

automaton parse_binary_plant(std::span<const unsigned char> bytes, const std::string& source) {
  const plant_view v = open_view(bytes.data(), bytes.size(), source);
  return copy_view(v, source);
}

binary_plant_info read_binary_plant_info(const std::filesystem::path& file) {
  const auto m = map_file(file);
  return open_view(m->bytes(), m->size, file.string()).info;
}

automaton read_binary_plant(const std::filesystem::path& file) {
  const loaded_file f = load_file(file);
  const plant_view v = open_view(f.bytes->bytes(), f.bytes->size, file.string());
  if (!little_endian_host()) return copy_view(v, file.string());
  return borrow_view(v, f.bytes, file.string(), &f.crc);
}

binary_plant_rows read_binary_plant_rows(const std::filesystem::path& file, std::uint64_t first,
                                         std::uint64_t last) {
  const std::string source = file.string();
  const auto m = map_file(file);
  const plant_view v = open_view(m->bytes(), m->size, source);
  const binary_plant_counts& c = v.layout().counts;
  if (first > last || last > c.states)
    fail(source, "rows",
         fmt::format("rows [{}, {}) are not a block of the {} states", first, last, c.states));
  binary_plant_rows r;
  r.first = first;
  r.last = last;
  r.offsets =
      copy_array<std::uint64_t>(v.at(binary_plant_section::offsets) + 8 * first, last - first + 1);
  const std::uint64_t base = r.offsets.front(), end = r.offsets.back();
  if (base > end || end > c.transitions)
    fail(source, section_where(binary_plant_section::offsets),
         fmt::format("rows [{}, {}) span transitions [{}, {}), not within the {} transitions",
                     first, last, base, end, c.transitions));
  r.transitions =
      copy_array<transition>(v.at(binary_plant_section::transitions) + 8 * base, end - base);
  check_rows(v, r.offsets.data(), r.transitions.data(), first, last, base, source);
  for (std::uint64_t& o : r.offsets) o -= base;
  if (c.flags & binary_plant_has_costs)
    r.costs = copy_array<double>(v.at(binary_plant_section::costs) + 8 * base, end - base);
  r.chi = copy_array<double>(v.at(binary_plant_section::chi) + 8 * first, last - first);
  r.marked = copy_array<unsigned char>(v.at(binary_plant_section::marked) + first, last - first);
  check_values(r.chi.data(), r.marked.data(), r.costs.empty() ? nullptr : r.costs.data(),
               last - first, end - base, first, base, source);
  r.info = v.info;
  return r;
}

}  // namespace musel
