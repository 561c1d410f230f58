// The DCM's journal (musel/dcm/journal.hpp): round trips, identity checks, recovery from torn
// and corrupt tails, the lock, and sync failures (RLIMIT_FSIZE in a forked child).
#include "musel/dcm/journal.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <system_error>
#include <vector>

#include "musel/error.hpp"

namespace fs = std::filesystem;

namespace {

struct record {
  std::uint8_t type = 0;
  std::vector<std::byte> payload;
  bool operator==(const record&) const = default;
};

std::vector<std::byte> bytes_of(const std::string& s) {
  std::vector<std::byte> out(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) out[i] = static_cast<std::byte>(s[i]);
  return out;
}

nlohmann::json model_identity() {
  return {{"states", {"idle", "search", "grasp"}}, {"theta", 0.05}, {"events", 7}};
}

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& file, const std::string& data) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
}

class Journal : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = fs::temp_directory_path() /
           ("musel-journal-test-" + std::to_string(::getpid()) + "-" + name);
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Opens the journal on dir_, collecting what it replays and warns.
  std::unique_ptr<musel::journal> open(const nlohmann::json& identity = model_identity()) {
    replayed.clear();
    warnings.clear();
    return std::make_unique<musel::journal>(
        dir_, identity,
        [this](std::uint8_t type, std::span<const std::byte> p) {
          replayed.push_back({type, {p.begin(), p.end()}});
        },
        [this](std::string_view m) { warnings.emplace_back(m); });
  }

  /// Writes `records` in a fresh journal, synced; returns each record's start offset.
  std::vector<std::uint64_t> write_records(const std::vector<record>& records) {
    auto j = open();
    std::vector<std::uint64_t> offsets;
    for (const record& r : records) {
      offsets.push_back(j->bytes());
      j->append(r.type, r.payload);
      EXPECT_FALSE(j->sync());
    }
    return offsets;
  }

  fs::path file() const { return dir_ / "journal"; }

  fs::path dir_;
  std::vector<record> replayed;
  std::vector<std::string> warnings;
};

std::vector<record> sample_records(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<record> out;
  for (std::size_t i = 0; i < n; ++i) {
    record r;
    r.type = static_cast<std::uint8_t>(1 + rng() % 255);
    // Mostly small, some empty, a few large.
    const std::size_t size = i % 17 == 0 ? 0 : i % 23 == 0 ? 70000 + rng() % 1000 : rng() % 300;
    for (std::size_t k = 0; k < size; ++k) r.payload.push_back(static_cast<std::byte>(rng()));
    out.push_back(std::move(r));
  }
  return out;
}

TEST_F(Journal, ANewJournalHasOnlyItsHeader) {
  auto j = open();
  EXPECT_EQ(j->records(), 0u);
  EXPECT_EQ(j->records_replayed(), 0u);
  EXPECT_EQ(j->file(), file());
  EXPECT_TRUE(fs::exists(dir_ / "lock"));
  const std::string data = read_bytes(file());
  EXPECT_EQ(j->bytes(), data.size());
  const std::string identity = model_identity().dump();
  ASSERT_EQ(data.size(), 8 + 8 + 1 + identity.size());
  EXPECT_EQ(data.substr(0, 8), "MUSELJ1\n");
  // Length 1 + identity, little-endian; type 0; the JSON.
  EXPECT_EQ(static_cast<unsigned char>(data[8]), (1 + identity.size()) & 0xff);
  EXPECT_EQ(data[12 + 4], '\0');
  EXPECT_EQ(data.substr(17), identity);
  EXPECT_TRUE(warnings.empty());
}

TEST_F(Journal, RecordsRoundTripExactlyAcrossReopens) {
  const std::vector<record> records = sample_records(300, 7);
  {
    auto j = open();
    for (std::size_t i = 0; i < records.size(); ++i) {
      j->append(records[i].type, records[i].payload);
      if (i % 10 == 9) {
        ASSERT_FALSE(j->sync());
      }
    }
    ASSERT_FALSE(j->sync());
    EXPECT_EQ(j->records(), records.size());
    EXPECT_EQ(j->bytes(), fs::file_size(file()));
  }
  auto j = open();
  for (const std::string& w : warnings) ADD_FAILURE() << w;
  EXPECT_EQ(replayed, records);
  EXPECT_EQ(j->records_replayed(), records.size());
  EXPECT_EQ(j->records(), records.size());
  EXPECT_EQ(j->bytes(), fs::file_size(file()));
  EXPECT_TRUE(warnings.empty());
}

TEST_F(Journal, AppendsAfterAReplayFollowTheReplayedRecords) {
  const std::vector<record> records = sample_records(12, 3);
  {
    auto j = open();
    for (std::size_t i = 0; i < 5; ++i) j->append(records[i].type, records[i].payload);
    ASSERT_FALSE(j->sync());
  }
  {
    auto j = open();
    EXPECT_EQ(replayed.size(), 5u);
    for (std::size_t i = 5; i < records.size(); ++i) j->append(records[i].type, records[i].payload);
    EXPECT_EQ(j->records_pending(), 7u);
    // No sync: the destructor syncs.
  }
  auto j = open();
  EXPECT_EQ(replayed, records);
}

TEST_F(Journal, DiscardDropsUnsyncedRecordsAndNothingReachesTheDiskBeforeSync) {
  auto j = open();
  const auto size = fs::file_size(file());
  j->append(1, bytes_of("kept"));
  ASSERT_FALSE(j->sync());
  const auto synced = fs::file_size(file());
  EXPECT_GT(synced, size);
  j->append(2, bytes_of("dropped"));
  j->append(3, bytes_of("dropped too"));
  EXPECT_EQ(fs::file_size(file()), synced);
  EXPECT_EQ(j->records_pending(), 2u);
  j->discard();
  EXPECT_EQ(j->records_pending(), 0u);
  EXPECT_FALSE(j->sync());
  j.reset();
  j = open();
  ASSERT_EQ(replayed.size(), 1u);
  EXPECT_EQ(replayed[0], (record{1, bytes_of("kept")}));
}

TEST_F(Journal, TypeZeroIsRefused) {
  auto j = open();
  EXPECT_THROW(j->append(0, {}), std::invalid_argument);
  EXPECT_EQ(j->records_pending(), 0u);
}

TEST_F(Journal, AnotherIdentityIsRefusedNamingTheFirstMismatch) {
  const std::vector<std::string> states = [] {
    std::vector<std::string> s;
    for (int i = 0; i < 43; ++i) s.push_back(fmt::format("s{}", i));
    s[7] = "search";
    return s;
  }();
  const nlohmann::json identity = {{"states", states}, {"theta", 0.05}, {"window", 400}};
  open(identity).reset();
  const std::string prefix = file().string() + " was written for another model: ";
  auto message = [&](const nlohmann::json& other) -> std::string {
    try {
      open(other);
    } catch (const musel::journal_error& e) {
      return e.what();
    }
    return "(opened)";
  };

  nlohmann::json shorter = identity;
  shorter["states"].erase(shorter["states"].size() - 1);
  EXPECT_EQ(message(shorter), prefix + "states: 43 in the journal, 42 here");

  nlohmann::json renamed = identity;
  renamed["states"][7] = "searching";
  EXPECT_EQ(message(renamed), prefix + "states[7]: 'search' in the journal, 'searching' here");

  nlohmann::json theta = identity;
  theta["theta"] = 0.1;
  EXPECT_EQ(message(theta), prefix + "theta: 0.05 in the journal, 0.1 here");

  nlohmann::json missing = identity;
  missing.erase("window");
  EXPECT_EQ(message(missing), prefix + "window: 400 in the journal, missing here");

  nlohmann::json extra = identity;
  extra["plant"] = {{"name", "robot"}};
  EXPECT_EQ(message(extra), prefix + "plant: missing in the journal, an object here");

  nlohmann::json nested = identity;
  nested["theta"] = {{"default", 0.05}};
  EXPECT_EQ(message(nested), prefix + "theta: 0.05 in the journal, an object here");

  // The same identity still opens, and the refusals changed nothing.
  EXPECT_EQ(message(identity), "(opened)");
  EXPECT_TRUE(warnings.empty());
}

TEST_F(Journal, ATornLastRecordIsCutAtItsStartAtEveryLength) {
  const std::vector<record> records = {{1, bytes_of("first")},
                                       {2, bytes_of("second record")},
                                       {3, bytes_of("the last one, 27 bytes")}};
  const std::vector<std::uint64_t> offsets = write_records(records);
  const std::string whole = read_bytes(file());
  const std::uint64_t last = offsets[2];
  ASSERT_EQ(whole.size(), last + 8 + 1 + records[2].payload.size());

  // Cut exactly at a record boundary: nothing to repair.
  write_bytes(file(), whole.substr(0, last));
  open();
  EXPECT_TRUE(warnings.empty());
  EXPECT_EQ(replayed.size(), 2u);

  for (std::uint64_t size = last + 1; size < whole.size(); ++size) {
    SCOPED_TRACE("file cut to " + std::to_string(size) + " bytes");
    write_bytes(file(), whole.substr(0, size));
    {
      auto j = open();
      EXPECT_EQ(replayed, std::vector<record>(records.begin(), records.begin() + 2));
      EXPECT_EQ(j->records(), 2u);
      EXPECT_EQ(j->bytes(), last);
      const std::uint64_t left = size - last;
      const std::string needs = left < 9
                                    ? "needs at least 9 bytes, " + std::to_string(left) + " left"
                                    : "needs " + std::to_string(whole.size() - last) + " bytes, " +
                                          std::to_string(left) + " left";
      ASSERT_EQ(warnings.size(), 1u);
      EXPECT_EQ(warnings[0], file().string() + ": record 3 at byte " + std::to_string(last) +
                                 " is torn (" + needs + "): cut the last " + std::to_string(left) +
                                 " bytes; 2 records kept");
    }
    EXPECT_EQ(fs::file_size(file()), last);
    open();
    EXPECT_TRUE(warnings.empty());
    EXPECT_EQ(replayed.size(), 2u);
  }
}

TEST_F(Journal, AFlippedBitCutsAtTheCorruptRecord) {
  std::vector<record> records;
  for (int i = 0; i < 5; ++i)
    records.push_back({std::uint8_t(10 + i), bytes_of(fmt::format("payload {}", i))});
  const std::vector<std::uint64_t> offsets = write_records(records);
  const std::string whole = read_bytes(file());
  const std::uint64_t middle = offsets[2];

  // One bit in the middle of its payload: a checksum mismatch.
  {
    std::string data = whole;
    data[middle + 8 + 1 + 4] ^= 0x10;
    write_bytes(file(), data);
    auto j = open();
    EXPECT_EQ(replayed, std::vector<record>(records.begin(), records.begin() + 2));
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_EQ(warnings[0], file().string() + ": record 3 at byte " + std::to_string(middle) +
                               " is corrupt (checksum mismatch): cut the last " +
                               std::to_string(whole.size() - middle) + " bytes; 2 records kept");
    EXPECT_EQ(fs::file_size(file()), middle);
    EXPECT_EQ(j->bytes(), middle);
  }
  // Any bit of any byte of the record (length, crc, type, payload): cut at the same place.
  for (std::uint64_t at = middle; at < offsets[3]; ++at) {
    for (int bit = 0; bit < 8; bit += 3) {
      SCOPED_TRACE("bit " + std::to_string(bit) + " of byte " + std::to_string(at));
      std::string data = whole;
      data[at] ^= static_cast<char>(1 << bit);
      write_bytes(file(), data);
      open();
      EXPECT_EQ(replayed.size(), 2u);
      EXPECT_EQ(warnings.size(), 1u);
      EXPECT_EQ(fs::file_size(file()), middle);
    }
  }
}

TEST_F(Journal, AbsurdLengthsAndTypeZeroAreCorrupt) {
  const std::vector<std::uint64_t> offsets =
      write_records({{1, bytes_of("a")}, {2, bytes_of("b")}});
  const std::string whole = read_bytes(file());
  {
    std::string data = whole;
    data[offsets[1] + 3] = '\x7f';  // length 0x7f000002
    write_bytes(file(), data);
    open();
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("record 2 at byte " + std::to_string(offsets[1]) +
                               " is corrupt (length 2130706434 over the 1 GiB limit)"),
              std::string::npos)
        << warnings[0];
  }
  {
    std::string data = whole.substr(0, offsets[1]) + std::string(9, '\0');
    write_bytes(file(), data);
    open();
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("is corrupt (length 0)"), std::string::npos) << warnings[0];
    EXPECT_EQ(replayed.size(), 1u);
  }
}

TEST_F(Journal, BadMagicIsRefusedAndTheFileLeftAlone) {
  fs::create_directories(dir_);
  const std::string data = "MUSELJ2\nsomething else entirely";
  write_bytes(file(), data);
  try {
    open();
    FAIL() << "opened";
  } catch (const musel::journal_error& e) {
    EXPECT_EQ(std::string(e.what()),
              file().string() + " is not a musel journal (bad magic at byte 0)");
  }
  EXPECT_EQ(read_bytes(file()), data);
  write_bytes(file(), "hello");  // short, and not a prefix of the magic
  EXPECT_THROW(open(), musel::journal_error);
  // The failed opens released the lock.
  write_bytes(file(), "");
  EXPECT_NO_THROW(open());
}

TEST_F(Journal, ATornHeaderStartsANewJournal) {
  { auto j = open(); }
  const std::string whole = read_bytes(file());
  for (std::size_t size : {std::size_t{3}, std::size_t{8}, std::size_t{12}, whole.size() - 1}) {
    SCOPED_TRACE(size);
    write_bytes(file(), whole.substr(0, size));
    {
      auto j = open();
      ASSERT_EQ(warnings.size(), 1u);
      EXPECT_NE(warnings[0].find("the header is torn"), std::string::npos) << warnings[0];
      EXPECT_EQ(j->records(), 0u);
    }
    EXPECT_EQ(read_bytes(file()), whole);
    open();
    EXPECT_TRUE(warnings.empty());
  }
}

TEST_F(Journal, ACorruptHeaderIsRefused) {
  { auto j = open(); }
  std::string data = read_bytes(file());
  data[20] ^= 1;
  write_bytes(file(), data);
  EXPECT_THROW(open(), musel::journal_error);
  EXPECT_EQ(read_bytes(file()), data);
}

TEST_F(Journal, TheLockKeepsASecondJournalOut) {
  auto first = open();
  try {
    open();
    FAIL() << "a second journal opened";
  } catch (const musel::journal_error& e) {
    EXPECT_EQ(std::string(e.what()), dir_.string() + " is in use by another musel serve (pid " +
                                         std::to_string(::getpid()) + ", " +
                                         (dir_ / "lock").string() +
                                         "); stop it or use another --state-dir");
  }
  first->append(5, bytes_of("still mine"));
  first.reset();
  auto second = open();
  EXPECT_EQ(replayed.size(), 1u);
}

TEST_F(Journal, AnExceptionFromTheReplayPropagatesAndReleasesTheLock) {
  write_records({{1, bytes_of("x")}});
  EXPECT_THROW(musel::journal(dir_, model_identity(),
                              [](std::uint8_t, std::span<const std::byte>) {
                                throw std::runtime_error("no");
                              }),
               std::runtime_error);
  EXPECT_NO_THROW(open());
}

// A failing sync: RLIMIT_FSIZE just above the synced size, in a child process (SIGXFSZ
// ignored, so write gets EFBIG); the child reports the first failed check by its exit code.
TEST_F(Journal, AFailedSyncCutsBackAndALaterSyncSucceeds) {
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    int code = 0;
    auto check = [&](bool ok, int fail_code) {
      if (!ok && code == 0) code = fail_code;
    };
    try {
      std::signal(SIGXFSZ, SIG_IGN);
      std::uint64_t synced = 0;
      {
        musel::journal j(dir_, model_identity(), [](std::uint8_t, std::span<const std::byte>) {});
        for (int i = 0; i < 5; ++i) j.append(1, bytes_of(fmt::format("record {}", i)));
        check(!j.sync(), 10);
        synced = j.bytes();
        check(fs::file_size(file()) == synced, 11);

        rlimit old{};
        ::getrlimit(RLIMIT_FSIZE, &old);
        rlimit low = old;
        low.rlim_cur = synced + 10;  // room for part of the next record only
        check(::setrlimit(RLIMIT_FSIZE, &low) == 0, 12);
        j.append(2, bytes_of(std::string(100, 'x')));
        j.append(3, bytes_of("y"));
        const std::error_code ec = j.sync();
        check(ec == std::errc::file_too_large, 13);
        check(j.bytes() == synced && j.records() == 5 && j.records_pending() == 0, 14);
        check(fs::file_size(file()) == synced, 15);
        // Still too big: fails again, and again leaves the file as it was.
        j.append(2, bytes_of(std::string(100, 'x')));
        check(static_cast<bool>(j.sync()), 16);
        check(fs::file_size(file()) == synced, 17);

        check(::setrlimit(RLIMIT_FSIZE, &old) == 0, 18);
        j.append(4, bytes_of("after"));
        check(!j.sync(), 19);
        check(j.records() == 6, 20);
      }
      std::vector<std::uint8_t> types;
      bool warned = false;
      musel::journal j(
          dir_, model_identity(),
          [&](std::uint8_t type, std::span<const std::byte>) { types.push_back(type); },
          [&](std::string_view) { warned = true; });
      check(types == std::vector<std::uint8_t>{1, 1, 1, 1, 1, 4}, 21);
      check(!warned, 22);
    } catch (...) {
      if (code == 0) code = 30;
    }
    ::_exit(code);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status)) << "the child died of signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0) << "the child's first failed check (see the test)";
}

}  // namespace
