#include "common/lux/game_codec.h"

#include <zlib.h>

#include <cstring>
#include <string>
#include <type_traits>
#include <limits>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/fnv.h"

namespace luxrl::lux {
namespace {

constexpr char kMagic[] = "LXGS";
constexpr size_t kMagicSize = 4;
// Far above any legal state (a 64x64 board with 1,000 robots a side is about
// 100 KB): a bound for decompression, not a rule of the game.
constexpr uint64_t kMaxRawBytes = uint64_t{8} << 20;
// Bounds on counts read from a snapshot, so a corrupt one cannot make the
// decoder allocate without limit.
constexpr uint64_t kMaxUnitsPerPlayer = 1 << 20;
constexpr uint64_t kMaxQueue = 1 << 16;

// One description of the State layout serves both directions: Io is Writer
// or Reader, and Visit(io, state) writes or fills every field in the same
// order.
class Writer {
 public:
  static constexpr bool kReading = false;
  void Int(int64_t v) {
    uint64_t z = (static_cast<uint64_t>(v) << 1) ^
                 static_cast<uint64_t>(v >> 63);  // zigzag
    while (z >= 0x80) {
      out_.push_back(static_cast<char>((z & 0x7f) | 0x80));
      z >>= 7;
    }
    out_.push_back(static_cast<char>(z));
  }
  template <class T>
  void Field(T& v) {
    Int(static_cast<int64_t>(v));
  }
  void Double(double& v) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof(bits));
    Int(static_cast<int64_t>(bits));
  }
  // Writes the size; `limit` matters only when reading.
  template <class V>
  void Size(V& v, uint64_t /*limit*/) {
    Int(static_cast<int64_t>(v.size()));
  }
  void Check(bool /*valid*/, const char* /*what*/) {}
  bool ok() const { return true; }
  std::string Take() { return std::move(out_); }

 private:
  std::string out_;
};

class Reader {
 public:
  static constexpr bool kReading = true;
  explicit Reader(std::string_view in) : in_(in) {}
  int64_t Int() {
    uint64_t z = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos_ >= in_.size()) return Fail("truncated");
      const uint8_t byte = static_cast<uint8_t>(in_[pos_++]);
      z |= static_cast<uint64_t>(byte & 0x7f) << shift;
      if ((byte & 0x80) == 0) {
        return static_cast<int64_t>(z >> 1) ^ -static_cast<int64_t>(z & 1);
      }
    }
    return Fail("varint longer than 10 bytes");
  }
  template <class T>
  void Field(T& v) {
    const int64_t x = Int();
    if (!ok()) return;
    if constexpr (std::is_enum_v<T>) {
      v = static_cast<T>(x);
    } else {
      if (x < static_cast<int64_t>(std::numeric_limits<T>::min()) ||
          x > static_cast<int64_t>(std::numeric_limits<T>::max())) {
        Fail("value out of range");
        return;
      }
      v = static_cast<T>(x);
    }
  }
  void Double(double& v) {
    const uint64_t bits = static_cast<uint64_t>(Int());
    std::memcpy(&v, &bits, sizeof(v));
  }
  template <class V>
  void Size(V& v, uint64_t limit) {
    const int64_t n = Int();
    if (n < 0 || static_cast<uint64_t>(n) > limit) {
      Fail(absl::StrCat("count ", n, " out of range"));
      v.clear();
      return;
    }
    v.resize(static_cast<size_t>(n));
  }
  void Check(bool valid, const char* what) {
    if (!valid) Fail(what);
  }
  bool ok() const { return error_.empty(); }
  bool at_end() const { return pos_ == in_.size(); }
  size_t pos() const { return pos_; }
  const std::string& error() const { return error_; }

 private:
  int64_t Fail(std::string what) {
    if (error_.empty()) error_ = absl::StrCat(what, " at byte ", pos_);
    pos_ = in_.size();
    return 0;
  }
  std::string_view in_;
  size_t pos_ = 0;
  std::string error_;
};

template <class Io, class V>
void Vector(Io& io, V& v, uint64_t limit) {
  io.Size(v, limit);
  for (auto& x : v) io.Field(x);
}

template <class Io>
void VisitCargo(Io& io, Cargo& c) {
  io.Field(c.ice);
  io.Field(c.ore);
  io.Field(c.water);
  io.Field(c.metal);
}

template <class Io>
void VisitCounts(Io& io, UnitTypeCounts& c) {
  io.Field(c.light);
  io.Field(c.heavy);
}

template <class Io>
void VisitStats(Io& io, Stats& s) {
  io.Field(s.action_queue_updates_total);
  io.Field(s.action_queue_updates_success);
  VisitCounts(io, s.consumption.power);
  io.Field(s.consumption.factory_power);
  io.Field(s.consumption.water);
  io.Field(s.consumption.metal);
  io.Field(s.consumption.ice);
  io.Field(s.consumption.ore);
  io.Field(s.destroyed.factory);
  VisitCounts(io, s.destroyed.robots);
  VisitCounts(io, s.destroyed.rubble);
  VisitCounts(io, s.destroyed.lichen);
  VisitCounts(io, s.generation.power);
  io.Field(s.generation.factory_power);
  io.Field(s.generation.water);
  io.Field(s.generation.metal);
  VisitCounts(io, s.generation.ice);
  VisitCounts(io, s.generation.ore);
  io.Field(s.generation.lichen);
  VisitCounts(io, s.generation.built);
  for (int64_t& v : s.pickup) io.Field(v);
  for (int64_t& v : s.transfer) io.Field(v);
}

template <class Io>
void VisitState(Io& io, State& s) {
  io.Field(s.env_steps);
  io.Field(s.global_id);
  Board& b = s.board;
  io.Field(b.size);
  io.Field(b.factories_per_team);
  io.Check(b.size >= 0 && b.size <= 1024, "board size out of range");
  if (!io.ok()) return;
  const uint64_t cells = static_cast<uint64_t>(b.size) * b.size;
  for (std::vector<int32_t>* layer :
       {&b.rubble, &b.ice, &b.ore, &b.lichen, &b.lichen_strains,
        &b.factory_occupancy}) {
    Vector(io, *layer, cells);
  }
  Vector(io, b.valid_spawns_mask, cells);
  for (int p = 0; p < kNumPlayers; ++p) {
    io.Size(s.units[p], kMaxUnitsPerPlayer);
    for (Unit& u : s.units[p]) {
      io.Field(u.id);
      io.Field(u.team);
      io.Field(u.type);
      io.Check(u.type == UnitType::kLight || u.type == UnitType::kHeavy,
               "bad unit type");
      io.Field(u.pos.x);
      io.Field(u.pos.y);
      io.Field(u.power);
      VisitCargo(io, u.cargo);
      io.Size(u.action_queue, kMaxQueue);
      for (UnitAction& a : u.action_queue) {
        io.Field(a.type);
        io.Field(a.direction);
        io.Field(a.resource);
        io.Field(a.amount);
        io.Field(a.repeat);
        io.Field(a.n);
      }
    }
    io.Size(s.factories[p], kMaxUnitsPerPlayer);
    for (Factory& f : s.factories[p]) {
      io.Field(f.id);
      io.Field(f.team);
      io.Field(f.pos.x);
      io.Field(f.pos.y);
      io.Field(f.power);
      VisitCargo(io, f.cargo);
      Vector(io, f.action_queue, kMaxQueue);
      Vector(io, f.grow_lichen_positions, cells);
      Vector(io, f.connected_lichen_positions, cells);
    }
    Team& t = s.teams[p];
    io.Field(t.exists);
    io.Field(t.team_id);
    io.Field(t.faction);
    io.Field(t.init_water);
    io.Field(t.init_metal);
    io.Field(t.factories_to_place);
    Vector(io, t.factory_strains, kMaxUnitsPerPlayer);
    io.Field(t.place_first);
    io.Field(t.bid.kind);
    io.Check(t.bid.kind == JsonNumber::Kind::kInt ||
                 t.bid.kind == JsonNumber::Kind::kFloat ||
                 t.bid.kind == JsonNumber::Kind::kBool,
             "bad bid kind");
    io.Field(t.bid.int_value);
    io.Double(t.bid.float_value);
    VisitStats(io, s.stats[p]);
  }
}

std::string RawEncoding(const Game& game) {
  Writer w;
  for (size_t i = 0; i < kMagicSize; ++i) w.Int(kMagic[i]);
  w.Int(kGameCodecVersion);
  w.Int(static_cast<int64_t>(EnvConfigHash(game.config())));
  State copy = game.state();  // Visit takes mutable references
  VisitState(w, copy);
  return w.Take();
}

}  // namespace

uint64_t EnvConfigHash(const EnvConfig& config) {
  return util::Fnv1a64(EnvConfigToJson(config));
}

uint64_t GameHash(const Game& game) { return util::Fnv1a64(RawEncoding(game)); }

std::string EncodeGame(const Game& game) {
  const std::string raw = RawEncoding(game);
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::string out(size, '\0');
  const int rc = compress2(reinterpret_cast<Bytef*>(out.data()), &size,
                           reinterpret_cast<const Bytef*>(raw.data()),
                           static_cast<uLong>(raw.size()), 6);
  // Only out-of-memory or a too small buffer fail, and the buffer is
  // compressBound's.
  if (rc != Z_OK) return std::string();
  out.resize(size);
  Writer header;
  header.Int(static_cast<int64_t>(raw.size()));
  return header.Take() + out;
}

absl::StatusOr<Game> DecodeGame(std::string_view snapshot,
                                const EnvConfig& config) {
  Reader header(snapshot);
  const int64_t raw_size = header.Int();
  if (!header.ok() || raw_size <= 0 ||
      static_cast<uint64_t>(raw_size) > kMaxRawBytes) {
    return absl::DataLossError("game snapshot: bad size header");
  }
  const size_t header_bytes = header.pos();
  std::string raw(static_cast<size_t>(raw_size), '\0');
  uLongf size = static_cast<uLongf>(raw_size);
  const std::string_view body = snapshot.substr(header_bytes);
  const int rc = uncompress(reinterpret_cast<Bytef*>(raw.data()), &size,
                            reinterpret_cast<const Bytef*>(body.data()),
                            static_cast<uLong>(body.size()));
  if (rc != Z_OK || size != static_cast<uLongf>(raw_size)) {
    return absl::DataLossError(
        absl::StrCat("game snapshot: bad compressed data (zlib ", rc, ")"));
  }
  Reader r(raw);
  for (size_t i = 0; i < kMagicSize; ++i) {
    if (r.Int() != kMagic[i]) {
      return absl::DataLossError("game snapshot: not a game snapshot");
    }
  }
  const int64_t version = r.Int();
  if (version != kGameCodecVersion) {
    return absl::InvalidArgumentError(absl::StrCat(
        "game snapshot of codec version ", version, "; this build reads ",
        kGameCodecVersion));
  }
  const uint64_t config_hash = static_cast<uint64_t>(r.Int());
  if (config_hash != EnvConfigHash(config)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "game snapshot made under another EnvConfig (hash ", config_hash,
        ", this one ", EnvConfigHash(config), ")"));
  }
  State state;
  state.config = config;
  VisitState(r, state);
  if (!r.ok()) {
    return absl::DataLossError(absl::StrCat("game snapshot: ", r.error()));
  }
  if (!r.at_end()) {
    return absl::DataLossError("game snapshot: trailing bytes");
  }
  absl::StatusOr<Game> game = Game::FromState(std::move(state));
  if (!game.ok()) {
    return absl::DataLossError(absl::StrCat("game snapshot: invalid state: ",
                                            game.status().message()));
  }
  return game;
}

}  // namespace luxrl::lux
