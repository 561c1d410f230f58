// The binary plant format (.mbp): round trips of every model of the test suite, the row-block
// reader against slices of the full read, the documented byte layout, and every kind of damage
// (truncation at every length, a flipped byte in each section, wrong magic, version and
// endianness, absurd counts) as a located parse_error.
#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/binary_plant.hpp"
#include "musel/io/model_file.hpp"
#include "support/fixtures.hpp"

using namespace musel;
namespace fs = std::filesystem;

namespace {

fs::path scratch() {
  const fs::path d = fs::path(MUSEL_BINARY_DIR) / "tests" / "binary-plant-scratch";
  fs::create_directories(d);
  return d;
}

std::vector<unsigned char> bytes_of(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& file, const std::vector<unsigned char>& b) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// Structure, costs, χ, marking, names, initial state, alphabet and event table, exactly.
void expect_same(const automaton& a, const automaton& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.name(), b.name());
  ASSERT_EQ(a.num_states(), b.num_states());
  ASSERT_EQ(a.num_transitions(), b.num_transitions());
  EXPECT_EQ(a.initial(), b.initial());
  EXPECT_TRUE(std::ranges::equal(a.offsets(), b.offsets()));
  EXPECT_TRUE(std::ranges::equal(a.transitions(), b.transitions()));
  EXPECT_EQ(a.has_costs(), b.has_costs());
  // Bitwise: -0.0 and every last bit survive.
  ASSERT_EQ(a.costs().size(), b.costs().size());
  if (a.has_costs()) {
    EXPECT_EQ(std::memcmp(a.costs().data(), b.costs().data(), a.costs().size_bytes()), 0);
  }
  ASSERT_EQ(a.chi().size(), b.chi().size());
  if (a.num_states() > 0) {
    EXPECT_EQ(std::memcmp(a.chi().data(), b.chi().data(), a.chi().size_bytes()), 0);
  }
  for (state_id s = 0; s < a.num_states(); ++s) EXPECT_EQ(a.marked(s), b.marked(s)) << s;
  EXPECT_EQ(a.has_state_names(), b.has_state_names());
  EXPECT_EQ(a.state_names(), b.state_names());
  EXPECT_EQ(a.alphabet(), b.alphabet());
  ASSERT_EQ(a.events().size(), b.events().size());
  for (event_id e = 0; e < a.events().size(); ++e) {
    EXPECT_EQ(a.events().name(e), b.events().name(e));
    EXPECT_EQ(a.events().controllable(e), b.events().controllable(e));
  }
}

automaton round_trip(const automaton& g, const std::string& stem) {
  const fs::path f = scratch() / (stem + ".mbp");
  write_binary_plant(g, f);
  return read_binary_plant(f);
}

// Every model file the tests and examples ship (and the libFAUDES corpus when present).
std::vector<fs::path> model_files() {
  std::vector<fs::path> out;
  const fs::path root(MUSEL_SOURCE_DIR);
  std::vector<fs::path> dirs = {root / "tests" / "data", root / "tests" / "cli" / "data",
                                root / "examples"};
  std::error_code ec;
  if (fs::is_directory(fs::path(MUSEL_SHARED_DIR) / "corpus" / "faudes" / "gen", ec))
    dirs.push_back(fs::path(MUSEL_SHARED_DIR) / "corpus" / "faudes" / "gen");
  for (const fs::path& d : dirs)
    for (const auto& e : fs::recursive_directory_iterator(d)) {
      const std::string ext = e.path().extension().string();
      if (e.is_regular_file() && (ext == ".yaml" || ext == ".json" || ext == ".gen"))
        out.push_back(e.path());
    }
  std::sort(out.begin(), out.end());
  return out;
}

// A small plant with every section: costs, names (one empty), an event outside the
// transitions (in the alphabet), one outside the alphabet, χ of both signs, a marking that
// differs from χ ≠ 0.
automaton full_plant() {
  auto ev = std::make_shared<event_table>();
  const event_id a = ev->add("a", true), b = ev->add("b"), blocked = ev->add("blocked", true);
  ev->add("unused");
  automaton_builder bld(ev, "full");
  const state_id s0 = bld.add_state("idle", 0.25), s1 = bld.add_state("busy|x", -0.5),
                 s2 = bld.add_state("done", 0.0);
  bld.add_transition(s0, a, s1, 0.5);
  bld.add_transition(s0, b, s2, 0.25);
  bld.add_transition(s1, b, s0, 0.75);
  bld.add_transition(s2, a, s2, -0.0);
  bld.add_to_alphabet(blocked);
  bld.set_initial(s0);
  bld.set_marked(s2, true);
  return std::move(bld).build();
}

// What a parse of `bytes` throws: the message, or "" when it parsed. The copying reader
// (parse_binary_plant) and the mapping one (read_binary_plant, which reads the file in place)
// must give the same message.
std::string error_of(const std::vector<unsigned char>& bytes) {
  std::string copied, mapped;
  try {
    (void)parse_binary_plant(bytes, "damaged.mbp");
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().front().file, "damaged.mbp");
    copied = e.diagnostics().front().message;
  }
  // One file a test process: ctest runs the tests in parallel, and rewriting a file another
  // process has mapped would end that one with SIGBUS.
  const fs::path file = scratch() / ("damaged-mapped-" + std::to_string(::getpid()) + ".mbp");
  write_bytes(file, bytes);
  try {
    (void)read_binary_plant(file);
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().front().file, file.string());
    mapped = e.diagnostics().front().message;
  }
  EXPECT_EQ(copied, mapped);
  return copied;
}

std::uint64_t get64(const std::vector<unsigned char>& b, std::size_t at) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | b[at + static_cast<std::size_t>(i)];
  return v;
}
void put64(std::vector<unsigned char>& b, std::size_t at, std::uint64_t v) {
  for (int i = 0; i < 8; ++i)
    b[at + static_cast<std::size_t>(i)] = static_cast<unsigned char>(v >> (8 * i));
}

// Recomputes the section CRCs and the header (its CRC included) of a file whose bytes were
// changed on purpose, so that the damage reaches the checks behind the checksums.
void reseal(std::vector<unsigned char>& b, const binary_plant_header& original) {
  binary_plant_header h = original;
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    const binary_plant_extent& x = h.layout.section[k];
    h.crc[k] =
        x.size
            ? static_cast<std::uint32_t>(crc32(0, b.data() + x.offset, static_cast<uInt>(x.size)))
            : 0;
  }
  const auto header = encode_binary_plant_header(h);
  std::copy(header.begin(), header.end(), b.begin());
}

}  // namespace

TEST(BinaryPlant, RoundTripsEveryModelOfTheTestSuite) {
  std::size_t tried = 0, round_tripped = 0;
  for (const fs::path& file : model_files()) {
    ++tried;
    automaton plant;
    try {
      plant = build_plant(read_model(file), missing_costs::zero);
    } catch (const std::exception&) {
      continue;  // a fixture of a reader's errors, not a model
    }
    if (plant.num_states() > 0 && plant.initial() == no_state) continue;
    const std::string stem = "suite-" + std::to_string(tried);
    expect_same(plant, round_trip(plant, stem), file.string());
    // read_model takes it too: one component, which build_plant gives back unchanged.
    expect_same(plant, build_plant(read_model(scratch() / (stem + ".mbp"))),
                file.string() + " via read_model");
    ++round_tripped;
  }
  // The examples and test data hold a dozen models, the libFAUDES corpus 40 more (30 of them
  // with an initial state); an empty list would make the loop above pass.
  std::error_code ec;
  const bool corpus = fs::is_directory(fs::path(MUSEL_SHARED_DIR) / "corpus" / "faudes", ec);
  EXPECT_GE(round_tripped, corpus ? 50u : 12u) << "of " << tried << " files";
}

TEST(BinaryPlant, RoundTripsGeneratedPlantsAndEdgeCases) {
  expect_same(full_plant(), round_trip(full_plant(), "full"), "full");
  const automaton chain = random_chain(3000, 7, 0.5, 0.9, 0.4, 3);
  expect_same(chain, round_trip(chain, "chain"), "chain");
  const automaton small = random_plant(40, 5, 2, 0.4, 9);
  expect_same(small, round_trip(small, "small"), "random_plant");
  automaton no_costs = small;
  no_costs.set_costs({});
  expect_same(no_costs, round_trip(no_costs, "no-costs"), "without costs");
  expect_same(automaton(), round_trip(automaton(), "empty"), "no states");
}

TEST(BinaryPlant, WritingTwiceGivesTheSameBytes) {
  write_binary_plant(full_plant(), scratch() / "twice-a.mbp");
  write_binary_plant(full_plant(), scratch() / "twice-b.mbp");
  EXPECT_EQ(bytes_of(scratch() / "twice-a.mbp"), bytes_of(scratch() / "twice-b.mbp"));
}

TEST(BinaryPlant, HeaderFieldsSitAtTheDocumentedOffsets) {
  const automaton g = full_plant();
  write_binary_plant(g, scratch() / "layout.mbp");
  const auto b = bytes_of(scratch() / "layout.mbp");
  ASSERT_GE(b.size(), binary_plant_header_size);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(b.data()), 8), std::string("MUSELBP\0", 8));
  EXPECT_EQ(b[8], 1);  // version 1, little-endian u32
  EXPECT_EQ(b[12], 0x04);
  EXPECT_EQ(b[15], 0x01);
  EXPECT_EQ(get64(b, 16), binary_plant_has_costs | binary_plant_has_names);
  EXPECT_EQ(get64(b, 24), 3u);
  EXPECT_EQ(get64(b, 32), 4u);
  EXPECT_EQ(get64(b, 40), 4u);
  // "full", then a, b, blocked, unused: 4 + 4 + 4 × 5 + 1 + 1 + 7 + 6 bytes.
  EXPECT_EQ(get64(b, 48), 43u);
  EXPECT_EQ(get64(b, 56), std::string("idlebusy|xdone").size());
  EXPECT_EQ(get64(b, 64), 0u);
  EXPECT_EQ(get64(b, 72), b.size());
  const binary_plant_layout l = binary_plant_layout::of(binary_plant_counts_of(g));
  EXPECT_EQ(l.file_size, b.size());
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    EXPECT_EQ(get64(b, 80 + 24 * k), l.section[k].offset) << k;
    EXPECT_EQ(get64(b, 88 + 24 * k), l.section[k].size) << k;
    EXPECT_EQ(l.section[k].offset % 64, 0u) << k;
  }
  EXPECT_EQ(l[binary_plant_section::events].offset, 512u);
  // The transitions section is the in-memory layout: {event, target} of state 0 first.
  const std::uint64_t t = l[binary_plant_section::transitions].offset;
  EXPECT_EQ(get64(b, t), g.transitions()[0].event | std::uint64_t{g.transitions()[0].target} << 32);
  const std::uint32_t header_crc = static_cast<std::uint32_t>(crc32(0, b.data(), 508));
  EXPECT_EQ(b[508] | b[509] << 8 | b[510] << 16 | std::uint32_t{b[511]} << 24, header_crc);
}

TEST(BinaryPlant, RowBlocksAreSlicesOfTheFullRead) {
  const automaton g = random_chain(1000, 6, 0.5, 0.9, 0.5, 17);
  const fs::path f = scratch() / "rows.mbp";
  write_binary_plant(g, f);
  const std::vector<std::pair<std::uint64_t, std::uint64_t>> blocks = {
      {0, 1000}, {0, 0}, {0, 1}, {999, 1000}, {250, 500}, {500, 500}, {333, 667}};
  for (const auto& [first, last] : blocks) {
    SCOPED_TRACE(std::to_string(first) + ".." + std::to_string(last));
    const binary_plant_rows r = read_binary_plant_rows(f, first, last);
    EXPECT_EQ(r.first, first);
    EXPECT_EQ(r.last, last);
    ASSERT_EQ(r.offsets.size(), last - first + 1);
    const std::uint64_t base = g.offsets()[first];
    for (std::uint64_t s = first; s <= last; ++s)
      EXPECT_EQ(r.offsets[s - first], g.offsets()[s] - base);
    const auto tr = g.transitions().subspan(base, g.offsets()[last] - base);
    EXPECT_TRUE(std::ranges::equal(r.transitions, tr));
    EXPECT_TRUE(std::ranges::equal(r.costs, g.costs().subspan(base, tr.size())));
    EXPECT_TRUE(std::ranges::equal(r.chi, g.chi().subspan(first, last - first)));
    for (std::uint64_t s = first; s < last; ++s) EXPECT_EQ(r.marked[s - first] != 0, g.marked(s));
    EXPECT_EQ(r.info.header.layout.counts.states, 1000u);
    EXPECT_EQ(r.info.events->size(), g.events().size());
    EXPECT_EQ(r.info.name, g.name());
  }
  for (const auto& [first, last] : {std::pair<std::uint64_t, std::uint64_t>{5, 4}, {0, 1001}}) {
    try {
      (void)read_binary_plant_rows(f, first, last);
      ADD_FAILURE() << "rows " << first << ".." << last << " accepted";
    } catch (const parse_error& e) {
      EXPECT_NE(std::string(e.what()).find("not a block of the 1000 states"), std::string::npos)
          << e.what();
    }
  }
}

TEST(BinaryPlant, EveryTruncationIsALocatedError) {
  const automaton g = full_plant();
  write_binary_plant(g, scratch() / "cut.mbp");
  const auto whole = bytes_of(scratch() / "cut.mbp");
  const binary_plant_layout l = binary_plant_layout::of(binary_plant_counts_of(g));
  ASSERT_EQ(error_of(whole), "");
  for (std::size_t n = 0; n < whole.size(); ++n) {
    const std::vector<unsigned char> cut(whole.begin(),
                                         whole.begin() + static_cast<std::ptrdiff_t>(n));
    const std::string e = error_of(cut);
    SCOPED_TRACE("prefix of " + std::to_string(n) + " bytes: " + e);
    if (n < binary_plant_header_size) {
      EXPECT_NE(e.find("binary plant: header: the file has " + std::to_string(n) + " bytes"),
                std::string::npos);
      continue;
    }
    // The section that is cut: the first one that does not end inside the prefix.
    std::size_t k = 0;
    while (k + 1 < binary_plant_sections && l.section[k].offset + l.section[k].size <= n) ++k;
    EXPECT_NE(e.find("section '" + std::string(to_string(static_cast<binary_plant_section>(k))) +
                     "': truncated: the file has " + std::to_string(n) + " bytes"),
              std::string::npos);
  }
  // And through a file, with its name.
  write_bytes(scratch() / "cut-file.mbp", {whole.begin(), whole.begin() + 600});
  try {
    (void)read_binary_plant(scratch() / "cut-file.mbp");
    ADD_FAILURE() << "a truncated file was read";
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().front().file, (scratch() / "cut-file.mbp").string());
  }
}

TEST(BinaryPlant, AFlippedByteNamesItsSection) {
  const automaton g = full_plant();
  write_binary_plant(g, scratch() / "flip.mbp");
  const auto whole = bytes_of(scratch() / "flip.mbp");
  const binary_plant_layout l = binary_plant_layout::of(binary_plant_counts_of(g));
  for (std::size_t k = 0; k < binary_plant_sections; ++k) {
    const binary_plant_extent& x = l.section[k];
    ASSERT_GT(x.size, 0u) << "full_plant has every section";
    for (std::uint64_t at : {x.offset, x.offset + x.size / 2, x.offset + x.size - 1}) {
      auto b = whole;
      b[at] ^= 0x10;
      EXPECT_NE(error_of(b).find("section '" +
                                 std::string(to_string(static_cast<binary_plant_section>(k))) +
                                 "': CRC-32 mismatch"),
                std::string::npos)
          << "byte " << at << ": " << error_of(b);
    }
  }
  // Every byte of the header past the magic, marker and version: the header's CRC, or a
  // field's own check first; never a parse.
  for (std::size_t at = 0; at < binary_plant_header_size; ++at) {
    auto b = whole;
    b[at] ^= 0x01;
    const std::string e = error_of(b);
    EXPECT_NE(e.find("binary plant: header: "), std::string::npos) << "byte " << at << ": " << e;
    if (at >= 16 && at < 508) {
      EXPECT_NE(e.find("CRC-32 mismatch"), std::string::npos) << at;
    }
  }
  // Padding between sections is zero.
  auto b = whole;
  const std::uint64_t pad =
      l[binary_plant_section::events].offset + l[binary_plant_section::events].size;
  ASSERT_LT(pad, l[binary_plant_section::alphabet].offset);
  b[pad] = 7;
  EXPECT_NE(error_of(b).find("section 'alphabet': padding byte " + std::to_string(pad)),
            std::string::npos)
      << error_of(b);
  // Trailing bytes.
  b = whole;
  b.push_back(0);
  EXPECT_NE(error_of(b).find("1 bytes after the last section"), std::string::npos) << error_of(b);
}

TEST(BinaryPlant, WrongMagicVersionAndEndianness) {
  write_binary_plant(full_plant(), scratch() / "head.mbp");
  const auto whole = bytes_of(scratch() / "head.mbp");
  const binary_plant_header h = read_binary_plant_info(scratch() / "head.mbp").header;
  auto b = whole;
  b[0] = 'X';
  EXPECT_NE(error_of(b).find("no MUSELBP magic"), std::string::npos) << error_of(b);
  b = whole;
  std::reverse(b.begin() + 12, b.begin() + 16);
  EXPECT_NE(error_of(b).find("written big-endian"), std::string::npos) << error_of(b);
  b = whole;
  b[13] = 0x77;
  EXPECT_NE(error_of(b).find("endianness marker 0x01027704"), std::string::npos) << error_of(b);
  binary_plant_header v2 = h;
  v2.version = 2;
  const auto header = encode_binary_plant_header(v2);
  b = whole;
  std::copy(header.begin(), header.end(), b.begin());
  EXPECT_NE(error_of(b).find("format version 2; this musel reads version 1"), std::string::npos)
      << error_of(b);
  const std::vector<unsigned char> text = {'m', 'u', 's', 'e', 'l', ':', ' ', '1', '\n'};
  EXPECT_NE(error_of(text).find("the file has 9 bytes, fewer than the 512-byte header"),
            std::string::npos);
}

TEST(BinaryPlant, AbsurdCountsAreRefusedBeforeAnyAllocation) {
  write_binary_plant(full_plant(), scratch() / "counts.mbp");
  const auto whole = bytes_of(scratch() / "counts.mbp");
  const binary_plant_header h = read_binary_plant_info(scratch() / "counts.mbp").header;
  struct change {
    std::size_t at;
    std::uint64_t value;
    std::string expected;
  };
  const std::vector<change> changes = {
      {24, std::uint64_t{1} << 40, "the number of states is too large"},
      {24, ~std::uint64_t{0}, "the number of states is too large"},
      {32, std::uint64_t{1} << 61, "the sizes are too large"},
      {32, ~std::uint64_t{0} / 8 + 1, "the sizes are too large"},
      {40, std::uint64_t{1} << 33, "the number of events is too large"},
      {48, ~std::uint64_t{0}, "the sizes are too large"},
      {56, ~std::uint64_t{0} - 7, "the sizes are too large"},
      {32, 1000000, "section table: 'transitions'"},
      {64, 3, "initial state 3 out of range (3 states)"},
      {64, binary_plant_no_initial, "no initial state among 3 states"},
      {16, 4, "unknown flags 0x4"},
      {72, 12, "file size field 12"},
  };
  for (const change& c : changes) {
    auto b = whole;
    put64(b, c.at, c.value);
    // The header's CRC made right again, so the field's own check speaks.
    const std::uint32_t crc = static_cast<std::uint32_t>(crc32(0, b.data(), 508));
    for (int i = 0; i < 4; ++i)
      b[508 + static_cast<std::size_t>(i)] = static_cast<unsigned char>(crc >> (8 * i));
    EXPECT_NE(error_of(b).find(c.expected), std::string::npos)
        << "byte " << c.at << " = " << c.value << ": " << error_of(b);
  }
  // Counts and section table consistent with each other but not with the file: truncated.
  binary_plant_header big = h;
  big.layout.counts.states = 1u << 30;
  big.layout = binary_plant_layout::of(big.layout.counts);
  big.initial = 0;
  auto b = whole;
  const auto header = encode_binary_plant_header(big);
  std::copy(header.begin(), header.end(), b.begin());
  EXPECT_NE(error_of(b).find("truncated"), std::string::npos) << error_of(b);
  EXPECT_THROW((void)binary_plant_layout::of({.states = std::uint64_t{1} << 32}), model_error);
}

TEST(BinaryPlant, BadValuesBehindGoodChecksums) {
  const automaton g = full_plant();
  write_binary_plant(g, scratch() / "values.mbp");
  const auto whole = bytes_of(scratch() / "values.mbp");
  const binary_plant_header h = read_binary_plant_info(scratch() / "values.mbp").header;
  const binary_plant_layout& l = h.layout;
  auto with = [&](auto edit) {
    auto b = whole;
    edit(b);
    reseal(b, h);
    return error_of(b);
  };
  using S = binary_plant_section;
  const std::uint64_t t = l[S::transitions].offset, o = l[S::offsets].offset;
  EXPECT_NE(with([&](auto& b) { b[t + 4] = 9; }).find("target 9 out of range (3 states)"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) { b[t] = 200; }).find("event 200 is not among the 4 events"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) { b[t] = 3; }).find("event 3 is not in the alphabet"),
            std::string::npos);
  // State 0's two transitions swapped: not sorted.
  EXPECT_NE(with([&](auto& b) {
              std::swap_ranges(b.begin() + static_cast<std::ptrdiff_t>(t),
                               b.begin() + static_cast<std::ptrdiff_t>(t + 8),
                               b.begin() + static_cast<std::ptrdiff_t>(t + 8));
            }).find("events not strictly increasing"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) { put64(b, o + 16, 1); }).find("state 1: row [2, 1)"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) { put64(b, o, 1); }).find("offsets run from 1 to 4"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) { b[l[S::chi].offset + 7] = 0x40; }).find("state 0: chi"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) {
              b[l[S::costs].offset + 7] = 0x7f;
              b[l[S::costs].offset + 6] = 0xf0;
            }).find("transition 0: cost inf is not a finite number"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) { b[l[S::marked].offset + 1] = 2; }).find("state 1: flag 2"),
            std::string::npos);
  EXPECT_NE(with([&](auto& b) { b[l[S::alphabet].offset] = 5; }).find("event 0: flag 5"),
            std::string::npos);
  // Events: a controllable flag of 2, a duplicate name, a name running past the section.
  const std::uint64_t ev = l[S::events].offset;  // u32 4, "full", then event 0: flag, u32, "a"
  EXPECT_NE(with([&](auto& b) { b[ev + 8] = 2; }).find("event 0: controllable flag 2"),
            std::string::npos);
  EXPECT_NE(
      with([&](auto& b) { b[ev + 8 + 5 + 1 + 5] = 'a'; }).find("the name 'a' is already event 0"),
      std::string::npos);
  EXPECT_NE(with([&](auto& b) { b[ev + 9] = 200; }).find("runs past the section's end"),
            std::string::npos);
  const std::uint64_t nm = l[S::names].offset;
  EXPECT_NE(with([&](auto& b) { put64(b, nm + 8, 99); }).find("state 0: name bytes [0, 99)"),
            std::string::npos);
}

TEST(BinaryPlant, AMappedPlantIsReadInPlaceAndCopiedOnWrite) {
  const fs::path file = scratch() / "in-place.mbp";
  write_binary_plant(full_plant(), file);
  const auto before = bytes_of(file);
  automaton g = read_binary_plant(file);
  EXPECT_TRUE(g.borrows_storage());
  const automaton shared = g;  // a copy shares the mapping
  EXPECT_TRUE(shared.borrows_storage());
  expect_same(g, full_plant(), "mapped");

  g.set_chi(0, 1.0);
  g.set_marked(1, true);
  g.set_cost(0, 0.125);
  std::vector<double> costs(g.num_transitions(), 0.0625);
  g.swap_costs(costs);
  EXPECT_EQ(costs, (std::vector<double>{0.125, 0.25, 0.75, 0.0}));  // the previous costs
  EXPECT_EQ(g.chi(0), 1.0);
  EXPECT_TRUE(g.marked(1));
  EXPECT_EQ(g.costs()[0], 0.0625);
  // The copy and the file are untouched; the mapping outlives the file's name.
  fs::remove(file);
  expect_same(shared, full_plant(), "shared copy");
  write_bytes(file, before);
  expect_same(read_binary_plant(file), full_plant(), "re-read");
}

TEST(BinaryPlant, BorrowedPartsAreCheckedLikeParts) {
  const automaton g = full_plant();
  auto keep = std::make_shared<int>(0);
  automaton::borrowed_parts p{.name = "b",
                              .events = g.events_ptr(),
                              .offsets = g.offsets(),
                              .transitions = g.transitions(),
                              .costs = g.costs(),
                              .chi = g.chi(),
                              .marked = {},
                              .initial = 0,
                              .owner = keep};
  std::vector<unsigned char> marked(g.num_states(), 0);
  p.marked = marked;
  const automaton b = automaton::from_borrowed(p);
  EXPECT_TRUE(b.borrows_storage());
  EXPECT_EQ(b.num_transitions(), g.num_transitions());
  EXPECT_EQ(b.alphabet(), (std::vector<event_id>{0, 1}));  // the events seen join it
  // A middle offset past the transitions is refused, not read.
  std::vector<std::uint64_t> offsets(g.offsets().begin(), g.offsets().end());
  offsets[1] = 99;
  p.offsets = offsets;
  try {
    (void)automaton::from_borrowed(p);
    ADD_FAILURE() << "no error";
  } catch (const model_error& e) {
    EXPECT_STREQ(e.what(), "automaton parts: offsets of state 0 are not a row");
  }
}

TEST(BinaryPlant, FilesThatAreNoPlants) {
  const fs::path missing = scratch() / "missing.mbp";
  fs::remove(missing);
  EXPECT_THROW((void)read_binary_plant(missing), parse_error);
  EXPECT_THROW((void)read_binary_plant(scratch()), parse_error);  // a folder
  write_bytes(scratch() / "empty.mbp", {});
  try {
    (void)read_binary_plant(scratch() / "empty.mbp");
    ADD_FAILURE();
  } catch (const parse_error& e) {
    EXPECT_NE(std::string(e.what()).find("the file has 0 bytes"), std::string::npos) << e.what();
  }
}

TEST(BinaryPlant, WriterRefusesWhatTheFormatCannotHold) {
  auto ev = std::make_shared<event_table>();
  automaton_builder b(ev, "no initial");
  b.add_state("a");
  EXPECT_THROW(write_binary_plant(std::move(b).build(), scratch() / "x.mbp"), model_error);
  EXPECT_FALSE(fs::exists(scratch() / "x.mbp"));
}

TEST(StreamedAtomicWrite, AFailingProducerLeavesNothing) {
  const fs::path f = scratch() / "streamed.bin";
  fs::remove(f);
  EXPECT_THROW(write_file_atomically(f,
                                     [](std::ostream& out) {
                                       out.write("abc", 3);
                                       throw model_error("stop");
                                     }),
               model_error);
  EXPECT_FALSE(fs::exists(f));
  for (const auto& e : fs::directory_iterator(scratch()))
    EXPECT_EQ(e.path().filename().string().find(".streamed.bin.tmp."), std::string::npos);
  write_file_atomically(f, [](std::ostream& out) {
    out.write("ab", 2);
    out.write("cd", 2);
  });
  EXPECT_EQ(bytes_of(f), (std::vector<unsigned char>{'a', 'b', 'c', 'd'}));
}

TEST(RandomSynthesisPlant, IsTheSynthesisBenchmarksPlant) {
  // bench/bench_synth.cpp: random_chain(n, 10, 0.90, 0.99, 0.5, 2024), χ ↦ 2χ − 1.
  automaton want = random_chain(2000, 10, 0.90, 0.99, 0.5, 2024);
  for (state_id s = 0; s < want.num_states(); ++s) want.set_chi(s, 2.0 * want.chi(s) - 1.0);
  const automaton got = random_synthesis_plant(2000);
  EXPECT_TRUE(std::ranges::equal(got.transitions(), want.transitions()));
  EXPECT_TRUE(std::ranges::equal(got.costs(), want.costs()));
  EXPECT_TRUE(std::ranges::equal(got.chi(), want.chi()));
  for (event_id e = 0; e < 10; ++e) EXPECT_EQ(got.events().controllable(e), e < 5) << e;
  EXPECT_TRUE(std::ranges::any_of(got.chi(), [](double c) { return c < -0.5; }));
}
