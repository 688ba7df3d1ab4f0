#include "common/lux/obs_json.h"

#include <nlohmann/json.hpp>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/lux/action_json.h"
#include "common/util/status_macros.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

std::string PlayerName(int p) { return p == 0 ? "player_0" : "player_1"; }

Json CargoJson(const Cargo& c) {
  Json j = Json::object();
  j["ice"] = c.ice;
  j["ore"] = c.ore;
  j["water"] = c.water;
  j["metal"] = c.metal;
  return j;
}

Json PosJson(Pos p) { return Json::array({p.x, p.y}); }

Json Grid(const Board& b, const std::vector<int32_t>& v) {
  Json out = Json::array();
  for (int x = 0; x < b.size; ++x) {
    Json col = Json::array();
    for (int y = 0; y < b.size; ++y) col.push_back(v[b.Index(x, y)]);
    out.push_back(std::move(col));
  }
  return out;
}

Json BoolGrid(const Board& b, const std::vector<uint8_t>& v) {
  Json out = Json::array();
  for (int x = 0; x < b.size; ++x) {
    Json col = Json::array();
    for (int y = 0; y < b.size; ++y) col.push_back(v[b.Index(x, y)] != 0);
    out.push_back(std::move(col));
  }
  return out;
}

// Sparse {"x,y": value} of the cells of the grid `now` that differ from the
// previous grid.
Json SparseDiff(const Json& now, const Json& previous) {
  Json out = Json::object();
  if (!now.is_array()) return out;
  for (size_t x = 0; x < now.size(); ++x) {
    const Json& col = now[x];
    const Json* prev_col = previous.is_array() && x < previous.size() &&
                                   previous[x].is_array() &&
                                   previous[x].size() == col.size()
                               ? &previous[x]
                               : nullptr;
    for (size_t y = 0; y < col.size(); ++y) {
      if (prev_col != nullptr && (*prev_col)[y] == col[y]) continue;
      out[absl::StrCat(x, ",", y)] = col[y];
    }
  }
  return out;
}

// ---- Parsing helpers: every accessor checks the type and names the path in
// its error.

absl::StatusOr<const Json*> Member(const Json& obj, const char* key,
                                   const std::string& where) {
  if (!obj.is_object())
    return absl::InvalidArgumentError(where + " is not an object");
  auto it = obj.find(key);
  if (it == obj.end())
    return absl::InvalidArgumentError(
        absl::StrCat(where, ".", key, " missing"));
  return &*it;
}

absl::StatusOr<Json*> MutableMember(Json& obj, const char* key,
                                    const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Member(obj, key, where));
  return const_cast<Json*>(v);
}

absl::StatusOr<int64_t> IntMember(const Json& obj, const char* key,
                                  const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Member(obj, key, where));
  if (!v->is_number_integer()) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ".", key, " is not an integer"));
  }
  return v->get<int64_t>();
}

absl::StatusOr<int> SmallIntMember(const Json& obj, const char* key,
                                   const std::string& where) {
  ASSIGN_OR_RETURN(int64_t v, IntMember(obj, key, where));
  if (v < INT32_MIN / 2 || v > INT32_MAX / 2) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ".", key, " is out of range"));
  }
  return static_cast<int>(v);
}

absl::StatusOr<Pos> PosMember(const Json& obj, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Member(obj, "pos", where));
  if (!v->is_array() || v->size() != 2 || !(*v)[0].is_number_integer() ||
      !(*v)[1].is_number_integer()) {
    return absl::InvalidArgumentError(where + ".pos is not [x, y]");
  }
  return Pos{(*v)[0].get<int>(), (*v)[1].get<int>()};
}

absl::StatusOr<Cargo> CargoMember(const Json& obj, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* c, Member(obj, "cargo", where));
  const std::string w = where + ".cargo";
  Cargo cargo;
  ASSIGN_OR_RETURN(cargo.ice, SmallIntMember(*c, "ice", w));
  ASSIGN_OR_RETURN(cargo.ore, SmallIntMember(*c, "ore", w));
  ASSIGN_OR_RETURN(cargo.water, SmallIntMember(*c, "water", w));
  ASSIGN_OR_RETURN(cargo.metal, SmallIntMember(*c, "metal", w));
  return cargo;
}

absl::StatusOr<int32_t> IdFromKey(const std::string& key,
                                  const std::string& prefix) {
  if (key.compare(0, prefix.size(), prefix) != 0 ||
      key.size() == prefix.size() || key.size() > prefix.size() + 9) {
    return absl::InvalidArgumentError("bad id " + key);
  }
  int32_t v = 0;
  for (size_t i = prefix.size(); i < key.size(); ++i) {
    if (key[i] < '0' || key[i] > '9')
      return absl::InvalidArgumentError("bad id " + key);
    v = v * 10 + (key[i] - '0');
  }
  return v;
}

absl::Status ReadGrid(const Json& board, const char* key, int size,
                      std::vector<int32_t>& out, int64_t lo, int64_t hi) {
  ASSIGN_OR_RETURN(const Json* g, Member(board, key, "board"));
  if (!g->is_array() || static_cast<int>(g->size()) != size) {
    return absl::InvalidArgumentError(
        absl::StrCat("board.", key, " is not ", size, " columns"));
  }
  out.assign(size * size, 0);
  for (int x = 0; x < size; ++x) {
    const Json& col = (*g)[x];
    if (!col.is_array() || static_cast<int>(col.size()) != size) {
      return absl::InvalidArgumentError(
          absl::StrCat("board.", key, "[", x, "] has wrong size"));
    }
    for (int y = 0; y < size; ++y) {
      if (!col[y].is_number_integer() || col[y].get<int64_t>() < lo ||
          col[y].get<int64_t>() > hi) {
        return absl::InvalidArgumentError(
            absl::StrCat("board.", key, "[", x, "][", y,
                         "] is not an integer in ", lo, "..", hi));
      }
      out[x * size + y] = col[y].get<int32_t>();
    }
  }
  return absl::OkStatus();
}

// `grid` is `size` columns of `size` values each (of any type).
absl::Status CheckGrid(const Json& grid, int size, const char* where,
                       const char* key) {
  bool ok = grid.is_array() && static_cast<int>(grid.size()) == size;
  for (size_t x = 0; ok && x < grid.size(); ++x) {
    ok = grid[x].is_array() && static_cast<int>(grid[x].size()) == size;
  }
  if (ok) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(where, key, " is not ", size, " columns of ", size));
}

absl::StatusOr<std::vector<UnitAction>> ReadQueue(const Json& q,
                                                  const std::string& where) {
  if (!q.is_array())
    return absl::InvalidArgumentError(where + " is not a list");
  std::vector<UnitAction> out;
  for (const Json& a : q) {
    if (!a.is_array() || a.size() != 6) {
      return absl::InvalidArgumentError(where + " holds a non-6-vector");
    }
    int64_t v[6];
    for (int i = 0; i < 6; ++i) {
      if (!a[i].is_number_integer())
        return absl::InvalidArgumentError(where + " non-integer");
      v[i] = a[i].get<int64_t>();
    }
    if (v[0] < 0 || v[0] >= kNumActionTypes) {
      return absl::InvalidArgumentError(where + " has an unknown action type");
    }
    out.push_back(UnitAction{v[0], v[1], v[2], v[3], v[4], v[5]});
  }
  return out;
}

}  // namespace

Json FullObservation(const State& s) {
  Json obs = Json::object();
  Json units = Json::object();
  Json teams = Json::object();
  Json factories = Json::object();
  for (int p = 0; p < kNumPlayers; ++p) {
    Json pu = Json::object();
    for (const Unit& u : s.units[p]) {
      Json j = Json::object();
      const std::string id = absl::StrCat("unit_", u.id);
      j["team_id"] = u.team;
      j["unit_id"] = id;
      j["power"] = u.power;
      j["unit_type"] = std::string(UnitTypeName(u.type));
      j["pos"] = PosJson(u.pos);
      j["cargo"] = CargoJson(u.cargo);
      Json q = Json::array();
      for (const UnitAction& a : u.action_queue) {
        q.push_back(Json::array(
            {a.type, a.direction, a.resource, a.amount, a.repeat, a.n}));
      }
      j["action_queue"] = std::move(q);
      pu[id] = std::move(j);
    }
    units[PlayerName(p)] = std::move(pu);
    Json pf = Json::object();
    for (const Factory& f : s.factories[p]) {
      Json j = Json::object();
      const std::string id = absl::StrCat("factory_", f.id);
      j["pos"] = PosJson(f.pos);
      j["power"] = f.power;
      j["cargo"] = CargoJson(f.cargo);
      j["unit_id"] = id;
      j["strain_id"] = f.id;
      j["team_id"] = f.team;
      pf[id] = std::move(j);
    }
    factories[PlayerName(p)] = std::move(pf);
    const Team& t = s.teams[p];
    if (t.exists) {
      Json j = Json::object();
      j["team_id"] = t.team_id;
      j["faction"] = kFactionNames[t.faction];
      j["water"] = t.init_water;
      j["metal"] = t.init_metal;
      j["factories_to_place"] = t.factories_to_place;
      j["factory_strains"] = t.factory_strains;
      j["place_first"] = t.place_first;
      j["bid"] = JsonNumberToJson(t.bid);
      teams[PlayerName(p)] = std::move(j);
    }
  }
  obs["units"] = std::move(units);
  obs["teams"] = std::move(teams);
  obs["factories"] = std::move(factories);
  const Board& b = s.board;
  Json board = Json::object();
  board["rubble"] = Grid(b, b.rubble);
  board["ore"] = Grid(b, b.ore);
  board["ice"] = Grid(b, b.ice);
  board["lichen"] = Grid(b, b.lichen);
  board["lichen_strains"] = Grid(b, b.lichen_strains);
  board["valid_spawns_mask"] = BoolGrid(b, b.valid_spawns_mask);
  board["factories_per_team"] = b.factories_per_team;
  obs["board"] = std::move(board);
  obs["real_env_steps"] = s.real_env_steps();
  obs["global_id"] = s.global_id;
  return obs;
}

Json ChangeObservation(const State& s, const Json& previous_full) {
  return ChangeObservationFromFull(FullObservation(s), previous_full);
}

Json ChangeObservationFromFull(Json obs, const Json& previous_full) {
  if (!obs.is_object() || !obs.contains("board") ||
      !obs.contains("real_env_steps"))
    return obs;
  Json& board = obs["board"];
  const int64_t real_env_steps = obs["real_env_steps"].get<int64_t>();
  const int64_t n = board.value("factories_per_team", 0);
  if (real_env_steps + 2 * n + 1 == 0)
    return obs;  // env_steps 0: the full observation
  board.erase("ore");
  board.erase("ice");
  if (real_env_steps >= 0) board.erase("valid_spawns_mask");
  const Json* prev_board = nullptr;
  if (previous_full.is_object() && previous_full.contains("board")) {
    prev_board = &previous_full["board"];
  }
  static const Json kNull = nullptr;
  for (const char* key : {"rubble", "lichen", "lichen_strains"}) {
    const Json& prev = prev_board != nullptr && prev_board->contains(key)
                           ? (*prev_board)[key]
                           : kNull;
    board[key] = SparseDiff(board[key], prev);
  }
  return obs;
}

absl::StatusOr<Json> ApplyChangeObservation(Json previous_full,
                                            const Json& delta, int map_size) {
  if (!previous_full.is_object() || !delta.is_object()) {
    return absl::InvalidArgumentError("observations must be objects");
  }
  ASSIGN_OR_RETURN(Json * prev_board,
                   MutableMember(previous_full, "board", "previous"));
  ASSIGN_OR_RETURN(const Json* delta_board, Member(delta, "board", "delta"));
  Json full = Json::object();
  for (const char* key : {"units", "teams", "factories"}) {
    ASSIGN_OR_RETURN(const Json* v, Member(delta, key, "delta"));
    full[key] = *v;
  }
  Json board = Json::object();
  for (const char* key : {"rubble", "ore", "ice", "lichen", "lichen_strains"}) {
    ASSIGN_OR_RETURN(Json * prev,
                     MutableMember(*prev_board, key, "previous.board"));
    RETURN_IF_ERROR(CheckGrid(*prev, map_size, "previous.board.", key));
    Json grid = std::move(*prev);
    if (std::string(key) == "ore" || std::string(key) == "ice") {
      board[key] = std::move(grid);
      continue;
    }
    ASSIGN_OR_RETURN(const Json* changes,
                     Member(*delta_board, key, "delta.board"));
    if (!changes->is_object()) {
      return absl::InvalidArgumentError(
          absl::StrCat("delta.board.", key, " is not sparse"));
    }
    for (const auto& [cell, value] : changes->items()) {
      const size_t comma = cell.find(',');
      int x = -1;
      int y = -1;
      if (comma != std::string::npos) {
        x = std::atoi(cell.substr(0, comma).c_str());
        y = std::atoi(cell.substr(comma + 1).c_str());
      }
      if (x < 0 || y < 0 || x >= map_size || y >= map_size) {
        return absl::InvalidArgumentError(absl::StrCat("bad cell key ", cell));
      }
      grid[x][y] = value;
    }
    board[key] = std::move(grid);
  }
  if (delta_board->contains("valid_spawns_mask")) {
    board["valid_spawns_mask"] = (*delta_board)["valid_spawns_mask"];
  } else {
    ASSIGN_OR_RETURN(
        const Json* prev_mask,
        Member(*prev_board, "valid_spawns_mask", "previous.board"));
    RETURN_IF_ERROR(CheckGrid(*prev_mask, map_size, "previous.board.",
                              "valid_spawns_mask"));
    Json mask = *prev_mask;
    // The engine clears the spawn diamond of a factory placed in the last
    // placement step, but that step's delta no longer carries the mask.
    for (const char* p : {"player_0", "player_1"}) {
      const Json& now =
          full["factories"].contains(p) ? full["factories"][p] : Json::object();
      const Json& before = previous_full.contains("factories") &&
                                   previous_full["factories"].contains(p)
                               ? previous_full["factories"][p]
                               : Json::object();
      for (const auto& [id, f] : now.items()) {
        if (before.contains(id)) continue;
        ASSIGN_OR_RETURN(Pos c, PosMember(f, "factory"));
        for (int dx = -6; dx <= 6; ++dx) {
          for (int dy = -6; dy <= 6; ++dy) {
            const int x = c.x + dx;
            const int y = c.y + dy;
            if (std::abs(dx) + std::abs(dy) > 6 || x < 0 || y < 0 ||
                x >= map_size || y >= map_size) {
              continue;
            }
            mask[x][y] = false;
          }
        }
      }
    }
    board["valid_spawns_mask"] = std::move(mask);
  }
  ASSIGN_OR_RETURN(const Json* fpt,
                   Member(*delta_board, "factories_per_team", "delta.board"));
  board["factories_per_team"] = *fpt;
  full["board"] = std::move(board);
  for (const char* key : {"real_env_steps", "global_id"}) {
    ASSIGN_OR_RETURN(const Json* v, Member(delta, key, "delta"));
    full[key] = *v;
  }
  return full;
}

absl::StatusOr<State> StateFromObservation(const Json& obs,
                                           const EnvConfig& config) {
  State s;
  s.config = config;
  ASSIGN_OR_RETURN(const Json* board, Member(obs, "board", "obs"));
  const int size = config.map_size;
  Board& b = s.board;
  b.size = size;
  RETURN_IF_ERROR(ReadGrid(*board, "rubble", size, b.rubble, 0, 1 << 20));
  RETURN_IF_ERROR(ReadGrid(*board, "ore", size, b.ore, 0, 1));
  RETURN_IF_ERROR(ReadGrid(*board, "ice", size, b.ice, 0, 1));
  RETURN_IF_ERROR(ReadGrid(*board, "lichen", size, b.lichen, 0, 1 << 20));
  RETURN_IF_ERROR(ReadGrid(*board, "lichen_strains", size, b.lichen_strains, -1,
                           INT32_MAX));
  {
    ASSIGN_OR_RETURN(const Json* m,
                     Member(*board, "valid_spawns_mask", "board"));
    if (!m->is_array() || static_cast<int>(m->size()) != size) {
      return absl::InvalidArgumentError(
          "board.valid_spawns_mask has wrong size");
    }
    b.valid_spawns_mask.assign(size * size, 0);
    for (int x = 0; x < size; ++x) {
      const Json& col = (*m)[x];
      if (!col.is_array() || static_cast<int>(col.size()) != size) {
        return absl::InvalidArgumentError(
            "board.valid_spawns_mask has wrong size");
      }
      for (int y = 0; y < size; ++y) {
        if (!col[y].is_boolean()) {
          return absl::InvalidArgumentError(
              "board.valid_spawns_mask holds a non-boolean");
        }
        b.valid_spawns_mask[x * size + y] = col[y].get<bool>() ? 1 : 0;
      }
    }
  }
  ASSIGN_OR_RETURN(b.factories_per_team,
                   SmallIntMember(*board, "factories_per_team", "board"));
  if (b.factories_per_team < 0 || b.factories_per_team > 1000) {
    return absl::InvalidArgumentError("board.factories_per_team out of range");
  }
  b.factory_occupancy.assign(size * size, -1);

  ASSIGN_OR_RETURN(int real_env_steps,
                   SmallIntMember(obs, "real_env_steps", "obs"));
  s.env_steps = real_env_steps + 2 * b.factories_per_team + 1;
  if (s.env_steps < 0)
    return absl::InvalidArgumentError("real_env_steps is too small");
  ASSIGN_OR_RETURN(s.global_id, SmallIntMember(obs, "global_id", "obs"));

  ASSIGN_OR_RETURN(const Json* units, Member(obs, "units", "obs"));
  ASSIGN_OR_RETURN(const Json* factories, Member(obs, "factories", "obs"));
  ASSIGN_OR_RETURN(const Json* teams, Member(obs, "teams", "obs"));
  if (!teams->is_object())
    return absl::InvalidArgumentError("obs.teams is not an object");
  for (int p = 0; p < kNumPlayers; ++p) {
    const std::string name = PlayerName(p);
    ASSIGN_OR_RETURN(const Json* pu, Member(*units, name.c_str(), "units"));
    if (!pu->is_object())
      return absl::InvalidArgumentError("units." + name + " not an object");
    for (const auto& [key, uj] : pu->items()) {
      const std::string where = "units." + name + "." + key;
      Unit u;
      ASSIGN_OR_RETURN(u.id, IdFromKey(key, "unit_"));
      u.team = p;
      ASSIGN_OR_RETURN(int team_id, SmallIntMember(uj, "team_id", where));
      if (team_id != p)
        return absl::InvalidArgumentError(where + ".team_id mismatch");
      ASSIGN_OR_RETURN(const Json* type, Member(uj, "unit_type", where));
      if (*type == "LIGHT") {
        u.type = UnitType::kLight;
      } else if (*type == "HEAVY") {
        u.type = UnitType::kHeavy;
      } else {
        return absl::InvalidArgumentError(where +
                                          ".unit_type is not LIGHT/HEAVY");
      }
      ASSIGN_OR_RETURN(u.power, SmallIntMember(uj, "power", where));
      ASSIGN_OR_RETURN(u.pos, PosMember(uj, where));
      ASSIGN_OR_RETURN(u.cargo, CargoMember(uj, where));
      ASSIGN_OR_RETURN(const Json* q, Member(uj, "action_queue", where));
      ASSIGN_OR_RETURN(u.action_queue, ReadQueue(*q, where + ".action_queue"));
      s.units[p].push_back(std::move(u));
    }
    ASSIGN_OR_RETURN(const Json* pf,
                     Member(*factories, name.c_str(), "factories"));
    if (!pf->is_object()) {
      return absl::InvalidArgumentError("factories." + name + " not an object");
    }
    for (const auto& [key, fj] : pf->items()) {
      const std::string where = "factories." + name + "." + key;
      Factory f;
      ASSIGN_OR_RETURN(f.id, IdFromKey(key, "factory_"));
      f.team = p;
      ASSIGN_OR_RETURN(int team_id, SmallIntMember(fj, "team_id", where));
      if (team_id != p)
        return absl::InvalidArgumentError(where + ".team_id mismatch");
      ASSIGN_OR_RETURN(f.power, SmallIntMember(fj, "power", where));
      ASSIGN_OR_RETURN(f.pos, PosMember(fj, where));
      ASSIGN_OR_RETURN(f.cargo, CargoMember(fj, where));
      if (f.pos.x < 1 || f.pos.y < 1 || f.pos.x > size - 2 ||
          f.pos.y > size - 2) {
        return absl::InvalidArgumentError(
            where + ".pos puts the footprint off the map");
      }
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          int32_t& cell =
              b.factory_occupancy[b.Index(f.pos.x + dx, f.pos.y + dy)];
          if (cell != -1)
            return absl::InvalidArgumentError(where + " overlaps a factory");
          cell = f.id;
        }
      }
      s.factories[p].push_back(std::move(f));
    }
    if (teams->contains(name)) {
      const Json& tj = (*teams)[name];
      const std::string where = "teams." + name;
      Team& t = s.teams[p];
      t.exists = true;
      ASSIGN_OR_RETURN(t.team_id, SmallIntMember(tj, "team_id", where));
      ASSIGN_OR_RETURN(const Json* faction, Member(tj, "faction", where));
      t.faction = -1;
      for (int i = 0; i < static_cast<int>(kFactionNames.size()); ++i) {
        if (*faction == kFactionNames[i]) t.faction = i;
      }
      if (t.faction < 0)
        return absl::InvalidArgumentError(where + ".faction unknown");
      ASSIGN_OR_RETURN(t.init_water, SmallIntMember(tj, "water", where));
      ASSIGN_OR_RETURN(t.init_metal, SmallIntMember(tj, "metal", where));
      ASSIGN_OR_RETURN(t.factories_to_place,
                       SmallIntMember(tj, "factories_to_place", where));
      ASSIGN_OR_RETURN(const Json* strains,
                       Member(tj, "factory_strains", where));
      if (!strains->is_array())
        return absl::InvalidArgumentError(where + ".factory_strains");
      for (const Json& st : *strains) {
        if (!st.is_number_integer() || st.get<int64_t>() < 0 ||
            st.get<int64_t>() >= s.global_id) {
          return absl::InvalidArgumentError(where +
                                            ".factory_strains holds a bad id");
        }
        t.factory_strains.push_back(st.get<int32_t>());
      }
      ASSIGN_OR_RETURN(const Json* place_first,
                       Member(tj, "place_first", where));
      if (!place_first->is_boolean())
        return absl::InvalidArgumentError(where + ".place_first");
      t.place_first = place_first->get<bool>();
      ASSIGN_OR_RETURN(const Json* bid, Member(tj, "bid", where));
      if (bid->is_boolean()) {
        t.bid = {JsonNumber::Kind::kBool, bid->get<bool>() ? 1 : 0, 0.0};
      } else if (bid->is_number_integer()) {
        t.bid = JsonNumber::Int(bid->get<int64_t>());
      } else if (bid->is_number_float()) {
        t.bid = JsonNumber::Float(bid->get<double>());
      } else {
        return absl::InvalidArgumentError(where + ".bid is not a number");
      }
    }
  }
  return s;
}

absl::StatusOr<Game> GameFromObservation(const Json& obs,
                                         const EnvConfig& config) {
  ASSIGN_OR_RETURN(State state, StateFromObservation(obs, config));
  return Game::FromState(std::move(state));
}

Json StatsToJson(const Stats& st) {
  auto by_type = [](const UnitTypeCounts& c) {
    Json j = Json::object();
    j["LIGHT"] = c.light;
    j["HEAVY"] = c.heavy;
    return j;
  };
  auto by_resource = [](const std::array<int64_t, kNumResources>& r) {
    Json j = Json::object();
    j["ice"] = r[0];
    j["ore"] = r[1];
    j["water"] = r[2];
    j["metal"] = r[3];
    j["power"] = r[4];
    return j;
  };
  Json j = Json::object();
  j["action_queue_updates_total"] = st.action_queue_updates_total;
  j["action_queue_updates_success"] = st.action_queue_updates_success;
  Json consumption = Json::object();
  consumption["power"] = by_type(st.consumption.power);
  consumption["power"]["FACTORY"] = st.consumption.factory_power;
  consumption["water"] = st.consumption.water;
  consumption["metal"] = st.consumption.metal;
  consumption["ice"] = st.consumption.ice;
  consumption["ore"] = st.consumption.ore;
  j["consumption"] = std::move(consumption);
  Json destroyed = Json::object();
  destroyed["FACTORY"] = st.destroyed.factory;
  destroyed["HEAVY"] = st.destroyed.robots.heavy;
  destroyed["LIGHT"] = st.destroyed.robots.light;
  destroyed["rubble"] = by_type(st.destroyed.rubble);
  destroyed["lichen"] = by_type(st.destroyed.lichen);
  j["destroyed"] = std::move(destroyed);
  Json generation = Json::object();
  generation["power"] = by_type(st.generation.power);
  generation["power"]["FACTORY"] = st.generation.factory_power;
  generation["water"] = st.generation.water;
  generation["metal"] = st.generation.metal;
  generation["ore"] = by_type(st.generation.ore);
  generation["ice"] = by_type(st.generation.ice);
  generation["lichen"] = st.generation.lichen;
  generation["built"] = by_type(st.generation.built);
  j["generation"] = std::move(generation);
  j["pickup"] = by_resource(st.pickup);
  j["transfer"] = by_resource(st.transfer);
  return j;
}

}  // namespace luxrl::lux
