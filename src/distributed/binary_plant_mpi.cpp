// The binary plant (musel/io/binary_plant.hpp) written and read by blocks of rows, with MPI-IO.
#include <fmt/format.h>
#include <mpi.h>
#include <unistd.h>
#include <zlib.h>

#include <bit>
#include <climits>
#include <filesystem>
#include <stdexcept>

#include "musel/distributed/compose.hpp"
#include "musel/error.hpp"
#include "musel/io/binary_plant.hpp"

namespace musel::distributed {

namespace {

int world_rank() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}
int world_size() {
  int s = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &s);
  return s;
}

std::uint32_t crc_of(const void* data, std::size_t bytes) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const auto* p = static_cast<const Bytef*>(data);
  while (bytes > 0) {
    const auto step = static_cast<uInt>(std::min<std::size_t>(bytes, 1u << 30));
    crc = crc32(crc, p, step);
    p += step;
    bytes -= step;
  }
  return static_cast<std::uint32_t>(crc);
}

// Every rank's (crc, length) of its piece of one section, joined in rank order on every rank.
std::uint32_t joined_crc(std::uint32_t crc, std::uint64_t length) {
  const int size = world_size();
  std::uint64_t mine[2] = {crc, length};
  std::vector<std::uint64_t> all(2 * static_cast<std::size_t>(size));
  MPI_Allgather(mine, 2, MPI_UINT64_T, all.data(), 2, MPI_UINT64_T, MPI_COMM_WORLD);
  uLong out = crc32(0L, Z_NULL, 0);
  for (int r = 0; r < size; ++r) {
    const auto c = static_cast<uLong>(all[2 * static_cast<std::size_t>(r)]);
    const auto len = static_cast<z_off_t>(all[2 * static_cast<std::size_t>(r) + 1]);
    out = crc32_combine(out, c, len);
  }
  return static_cast<std::uint32_t>(out);
}

class mpi_file {
 public:
  mpi_file(const std::string& path) : path_(path) {
    int rc = MPI_File_open(MPI_COMM_WORLD, path.c_str(), MPI_MODE_CREATE | MPI_MODE_WRONLY,
                           MPI_INFO_NULL, &fh_);
    ok_ = rc == MPI_SUCCESS;
    if (ok_) MPI_File_set_errhandler(fh_, MPI_ERRORS_RETURN);
  }
  ~mpi_file() {
    if (open()) MPI_File_close(&fh_);
  }
  bool open() const { return fh_ != MPI_FILE_NULL; }
  bool ok() const { return ok_; }
  // Independent write in pieces of at most 1 GiB (MPI counts are int).
  void write(std::uint64_t offset, const void* data, std::size_t bytes) {
    const auto* p = static_cast<const char*>(data);
    while (ok_ && bytes > 0) {
      const std::size_t step = std::min<std::size_t>(bytes, 1u << 30);
      MPI_Status st;
      ok_ = MPI_File_write_at(fh_, static_cast<MPI_Offset>(offset), p, static_cast<int>(step),
                              MPI_BYTE, &st) == MPI_SUCCESS;
      offset += step;
      p += step;
      bytes -= step;
    }
  }
  void set_size(std::uint64_t bytes) {
    if (ok_) ok_ = MPI_File_set_size(fh_, static_cast<MPI_Offset>(bytes)) == MPI_SUCCESS;
  }
  void close() {
    if (open()) ok_ = MPI_File_close(&fh_) == MPI_SUCCESS && ok_;
  }

 private:
  std::string path_;
  MPI_File fh_ = MPI_FILE_NULL;
  bool ok_ = false;
};

// True on every rank when `ok` is true on every rank.
bool all_ok(bool ok) {
  int mine = ok ? 1 : 0, all = 0;
  MPI_Allreduce(&mine, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  return all == 1;
}

}  // namespace

void write_binary_plant_mpi(const row_block& rows, const std::string& name,
                            std::span<const unsigned char> alphabet,
                            const std::filesystem::path& file) {
  if constexpr (std::endian::native != std::endian::little)
    throw model_error("binary plants are little-endian; this host is not");
  const int rank = world_rank(), size = world_size();
  const std::uint64_t m_here = rows.transitions.size();
  std::uint64_t m_all = 0, t0 = 0;
  MPI_Allreduce(&m_here, &m_all, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
  MPI_Exscan(&m_here, &t0, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
  if (rank == 0) t0 = 0;  // MPI_Exscan leaves rank 0's result undefined
  const bool costs = all_ok(rows.costs.size() == rows.transitions.size() &&
                            (!rows.costs.empty() || rows.transitions.empty())) &&
                     m_all > 0;
  const std::string events = encode_binary_plant_events(name, *rows.events);
  binary_plant_counts counts;
  counts.states = rows.num_states;
  counts.transitions = m_all;
  counts.events = rows.events->size();
  counts.event_bytes = events.size();
  counts.name_bytes = 0;
  counts.flags = costs ? binary_plant_has_costs : 0;
  const binary_plant_layout layout = binary_plant_layout::of(counts);

  // A temporary name beside the file, the same on every rank.
  long tag = rank == 0 ? static_cast<long>(::getpid()) : 0;
  MPI_Bcast(&tag, 1, MPI_LONG, 0, MPI_COMM_WORLD);
  const std::filesystem::path tmp = file.string() + fmt::format(".tmp{}", tag);
  mpi_file f(tmp.string());
  if (!all_ok(f.ok()))
    throw std::runtime_error(fmt::format("{}: cannot create the file (MPI-IO)", tmp.string()));
  f.set_size(0);
  f.set_size(layout.file_size);

  // Offsets: this rank's rows [first, last), global; the last rank adds offsets[n].
  const std::size_t nr = rows.num_rows();
  std::vector<std::uint64_t> off(nr + (rank == size - 1 ? 1 : 0));
  for (std::size_t i = 0; i < off.size(); ++i) off[i] = t0 + rows.offsets[i];
  const auto sec = [&](binary_plant_section s) { return layout[s]; };
  f.write(layout.row_offset(rows.first), off.data(), off.size() * 8);
  f.write(layout.transition_offset(t0), rows.transitions.data(), rows.transitions.size() * 8);
  if (costs) f.write(layout.cost_offset(t0), rows.costs.data(), rows.costs.size() * 8);
  f.write(layout.chi_offset(rows.first), rows.chi.data(), nr * 8);
  f.write(layout.marked_offset(rows.first), rows.marked.data(), nr);
  binary_plant_header h;
  h.layout = layout;
  h.initial = rows.initial == no_state ? binary_plant_no_initial : rows.initial;
  h.crc[2] = joined_crc(crc_of(off.data(), off.size() * 8), off.size() * 8);
  h.crc[3] = joined_crc(crc_of(rows.transitions.data(), m_here * 8), m_here * 8);
  h.crc[4] = costs ? joined_crc(crc_of(rows.costs.data(), m_here * 8), m_here * 8) : 0;
  h.crc[5] = joined_crc(crc_of(rows.chi.data(), nr * 8), nr * 8);
  h.crc[6] = joined_crc(crc_of(rows.marked.data(), nr), nr);
  if (rank == 0) {
    f.write(sec(binary_plant_section::events).offset, events.data(), events.size());
    h.crc[0] = crc_of(events.data(), events.size());
    std::vector<unsigned char> alpha(rows.events->size(), 0);
    for (std::size_t e = 0; e < alpha.size() && e < alphabet.size(); ++e)
      alpha[e] = alphabet[e] ? 1 : 0;
    f.write(sec(binary_plant_section::alphabet).offset, alpha.data(), alpha.size());
    h.crc[1] = crc_of(alpha.data(), alpha.size());
    const auto bytes = encode_binary_plant_header(h);
    f.write(0, bytes.data(), bytes.size());
  }
  f.close();
  if (!all_ok(f.ok())) {
    if (rank == 0) std::filesystem::remove(tmp);
    throw std::runtime_error(
        fmt::format("{}: writing the binary plant failed (MPI-IO)", file.string()));
  }
  std::error_code ec;
  if (rank == 0) std::filesystem::rename(tmp, file, ec);
  if (!all_ok(!ec)) {
    if (rank == 0) std::filesystem::remove(tmp);
    throw std::runtime_error(
        fmt::format("{}: cannot rename the finished file: {}", file.string(), ec.message()));
  }
}

row_block read_rows(const std::filesystem::path& file, int rank, int size) {
  const binary_plant_info info = read_binary_plant_info(file);
  const std::uint64_t n = info.header.layout.counts.states;
  auto [first, last] = rank_rows(n, rank, size);
  binary_plant_rows r = read_binary_plant_rows(file, first, last);
  row_block b;
  b.num_states = n;
  b.first = first;
  b.last = last;
  b.initial = r.info.header.initial == binary_plant_no_initial
                  ? no_state
                  : static_cast<state_id>(r.info.header.initial);
  b.events = r.info.events;
  b.offsets = std::move(r.offsets);
  b.transitions = std::move(r.transitions);
  b.costs = std::move(r.costs);
  b.chi = std::move(r.chi);
  b.marked = std::move(r.marked);
  return b;
}

}  // namespace musel::distributed
