// CiA 306 EDS reader (the writer and the data type tables are in canopen_eds_write.cpp). Strict
// where a wrong file would mislead a check (a number that does not parse, an object listed
// without its section, SubNumber against the sub-sections, a key or section given twice), lenient
// about what checks do not use (unknown sections and keys). Just above 500 lines: the reader is
// one pass over the file with its own error positions; the writer is apart already.
#include "teleop/drivers/canopen/eds.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "teleop/error.hpp"

namespace teleop::drivers::canopen {

namespace {

std::string lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim(std::string_view text) noexcept {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front()))) text.remove_prefix(1);
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.remove_suffix(1);
  return text;
}

// CiA 306 integers: decimal, 0x hexadecimal, or octal with a leading 0; an optional sign.
std::optional<std::int64_t> parse_integer(std::string_view text) noexcept {
  text = trim(text);
  bool negative = false;
  if (!text.empty() && (text.front() == '-' || text.front() == '+')) {
    negative = text.front() == '-';
    text.remove_prefix(1);
  }
  if (text.empty()) return std::nullopt;
  unsigned base = 10;
  if (text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X')) {
    base = 16;
    text.remove_prefix(2);
  } else if (text.size() > 1 && text[0] == '0') {
    base = 8;
    text.remove_prefix(1);
  }
  std::uint64_t value = 0;
  for (const char c : text) {
    unsigned digit = 0;
    if (c >= '0' && c <= '9') {
      digit = static_cast<unsigned>(c - '0');
    } else if (c >= 'a' && c <= 'f') {
      digit = static_cast<unsigned>(c - 'a' + 10);
    } else if (c >= 'A' && c <= 'F') {
      digit = static_cast<unsigned>(c - 'A' + 10);
    } else {
      return std::nullopt;
    }
    if (digit >= base) return std::nullopt;
    if (value > (std::numeric_limits<std::uint64_t>::max() - digit) / base) return std::nullopt;
    value = value * base + digit;
  }
  // Unsigned64 values above INT64_MAX (all bits set, as some files write) keep their bits.
  if (negative) {
    if (value > std::uint64_t{1} << 63U) return std::nullopt;
    return static_cast<std::int64_t>(0 - value);
  }
  return static_cast<std::int64_t>(value);
}

// "$NODEID+0x180", "0x180+$NODEID", "$NODEID", plain numbers.
std::optional<std::int64_t> evaluate_default(std::string_view text, NodeId node) noexcept {
  text = trim(text);
  std::int64_t sum = 0;
  while (!text.empty()) {
    const std::size_t plus = text.find('+', 1);
    std::string_view term = trim(text.substr(0, plus));
    text = plus == std::string_view::npos ? std::string_view{} : text.substr(plus + 1);
    if (term.size() == 7 && lower(term) == "$nodeid") {
      sum += node;
      continue;
    }
    const auto value = parse_integer(term);
    if (!value) return std::nullopt;
    sum += *value;
  }
  return sum;
}

struct Key {
  std::string value;
  int line = 0;
};
struct Section {
  std::string name;  // as written
  int line = 0;
  std::map<std::string, Key> keys;  // by lower-case key
  const Key* find(const char* key) const {
    const auto it = keys.find(key);
    return it == keys.end() ? nullptr : &it->second;
  }
};

class Reader {
 public:
  Reader(std::string_view text, const std::string& source) : source_(source) { split(text); }

  EdsFile read() {
    EdsFile file;
    file.source = source_;
    if (const Section* s = section("fileinfo")) read_file_info(*s, file.file_info);
    if (const Section* s = section("deviceinfo")) read_device_info(*s, file.device_info);
    file.mandatory = read_list("mandatoryobjects");
    file.optional = read_list("optionalobjects");
    file.manufacturer = read_list("manufacturerobjects");
    read_objects(file);
    for (const auto* list : {&file.mandatory, &file.optional, &file.manufacturer}) {
      for (const std::uint16_t index : *list) {
        if (file.find(index) == nullptr) {
          char name[8];
          std::snprintf(name, sizeof name, "%04X", unsigned{index});
          fail(list_line(list == &file.mandatory   ? "mandatoryobjects"
                         : list == &file.optional ? "optionalobjects"
                                                  : "manufacturerobjects"),
               "object list", std::string("0x") + name, std::string("a section [") + name + "]");
        }
      }
    }
    return file;
  }

 private:
  [[noreturn]] void fail(int line, const std::string& what, const std::string& found, const std::string& expected) const {
    throw Error(ErrorKind::configuration,
                source_ + ":" + std::to_string(line) + ": " + what + ": found " + found + ", expected " + expected);
  }
  [[noreturn]] void fail_key(const Section& s, const char* key, const Key& k, const std::string& expected) const {
    fail(k.line, "[" + s.name + "] " + key, "'" + k.value + "'", expected);
  }

  void split(std::string_view text) {
    int line_no = 0;
    Section* current = nullptr;
    while (!text.empty() || line_no == 0) {
      const std::size_t end = text.find('\n');
      std::string_view line = text.substr(0, end);
      text = end == std::string_view::npos ? std::string_view{} : text.substr(end + 1);
      ++line_no;
      line = trim(line);
      if (line.empty() || line.front() == ';' || line.front() == '#') {
        if (text.empty()) break;
        continue;
      }
      if (line.front() == '[') {
        if (line.back() != ']' || line.size() < 3) fail(line_no, "section", "'" + std::string(line) + "'", "[NAME]");
        const std::string name(trim(line.substr(1, line.size() - 2)));
        const std::string key = lower(name);
        if (const auto it = sections_.find(key); it != sections_.end()) {
          fail(line_no, "section [" + name + "]", "a second one", "each section once (the first is at line " +
                                                                     std::to_string(it->second.line) + ")");
        }
        current = &sections_[key];
        current->name = name;
        current->line = line_no;
        order_.push_back(key);
      } else {
        const std::size_t eq = line.find('=');
        if (eq == std::string_view::npos || current == nullptr) {
          fail(line_no, current == nullptr ? "line" : "[" + current->name + "]", "'" + std::string(line) + "'",
               current == nullptr ? "a [section] first" : "KEY=VALUE");
        }
        const std::string key = lower(trim(line.substr(0, eq)));
        if (const auto it = current->keys.find(key); it != current->keys.end()) {
          fail(line_no, "[" + current->name + "] " + std::string(trim(line.substr(0, eq))), "a second value",
               "each key once (the first is at line " + std::to_string(it->second.line) + ")");
        }
        current->keys[key] = Key{std::string(trim(line.substr(eq + 1))), line_no};
      }
      if (text.empty()) break;
    }
  }

  const Section* section(const std::string& lower_name) const {
    const auto it = sections_.find(lower_name);
    return it == sections_.end() ? nullptr : &it->second;
  }
  int list_line(const char* name) const {
    const Section* s = section(name);
    return s != nullptr ? s->line : 0;
  }

  std::int64_t integer(const Section& s, const char* key, const Key& k, std::int64_t min, std::int64_t max) const {
    const auto value = parse_integer(k.value);
    if (!value || *value < min || *value > max) {
      fail_key(s, key, k, "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
    }
    return *value;
  }
  std::optional<std::int64_t> integer_opt(const Section& s, const char* key, std::int64_t min, std::int64_t max) const {
    const Key* k = s.find(key);
    if (k == nullptr || k->value.empty()) return std::nullopt;
    return integer(s, key, *k, min, max);
  }
  bool flag(const Section& s, const char* key, bool fallback) const {
    const auto v = integer_opt(s, key, 0, 1);
    return v ? *v == 1 : fallback;
  }
  std::string text(const Section& s, const char* key) const {
    const Key* k = s.find(key);
    return k != nullptr ? k->value : std::string{};
  }

  void read_file_info(const Section& s, EdsFileInfo& info) const {
    info.file_name = text(s, "filename");
    info.description = text(s, "description");
    info.created_by = text(s, "createdby");
    info.creation_date = text(s, "creationdate");
    if (s.find("edsversion") != nullptr) info.eds_version = text(s, "edsversion");
    info.file_version = static_cast<std::uint8_t>(integer_opt(s, "fileversion", 0, 255).value_or(1));
    info.file_revision = static_cast<std::uint8_t>(integer_opt(s, "filerevision", 0, 255).value_or(0));
  }

  void read_device_info(const Section& s, EdsDeviceInfo& info) const {
    info.line = s.line;
    info.vendor_name = text(s, "vendorname");
    info.product_name = text(s, "productname");
    info.order_code = text(s, "ordercode");
    const auto u32 = [&](const char* key) -> std::optional<std::uint32_t> {
      const auto v = integer_opt(s, key, 0, 0xFFFF'FFFF);
      return v ? std::optional<std::uint32_t>(static_cast<std::uint32_t>(*v)) : std::nullopt;
    };
    info.vendor_number = u32("vendornumber");
    info.product_number = u32("productnumber");
    info.revision_number = u32("revisionnumber");
    info.nr_of_rx_pdo = static_cast<std::uint8_t>(integer_opt(s, "nrofrxpdo", 0, 512).value_or(0) & 0xFF);
    info.nr_of_tx_pdo = static_cast<std::uint8_t>(integer_opt(s, "nroftxpdo", 0, 512).value_or(0) & 0xFF);
    info.granularity = static_cast<std::uint8_t>(integer_opt(s, "granularity", 0, 64).value_or(8));
    info.simple_boot_up_slave = flag(s, "simplebootupslave", true);
    info.lss_supported = flag(s, "lss_supported", false);
    for (const int rate : {10, 20, 50, 125, 250, 500, 800, 1000}) {
      const std::string key = "baudrate_" + std::to_string(rate);
      if (flag(s, key.c_str(), false)) info.baud_rates_kbit.push_back(rate);
    }
  }

  std::vector<std::uint16_t> read_list(const char* name) const {
    std::vector<std::uint16_t> list;
    const Section* s = section(name);
    if (s == nullptr) return list;
    const Key* count = s->find("supportedobjects");
    if (count == nullptr) fail(s->line, "[" + s->name + "] SupportedObjects", "nothing", "the number of objects");
    const auto n = integer(*s, "SupportedObjects", *count, 0, 0xFFFF);
    for (std::int64_t i = 1; i <= n; ++i) {
      const std::string key = std::to_string(i);
      const Key* k = s->find(key.c_str());
      if (k == nullptr) {
        fail(count->line, "[" + s->name + "] " + key, "nothing",
             "entries 1.." + std::to_string(n) + " (SupportedObjects=" + std::to_string(n) + ")");
      }
      list.push_back(static_cast<std::uint16_t>(integer(*s, key.c_str(), *k, 1, 0xFFFF)));
    }
    return list;
  }

  // "1018" -> index; "1018sub2" -> index and sub. False for any other section name.
  static bool object_name(const std::string& name, std::uint16_t& index, int& sub) {
    sub = -1;
    if (name.size() != 4 && !(name.size() > 7 && name.substr(4, 3) == "sub")) return false;
    for (std::size_t i = 0; i < 4; ++i) {
      if (!std::isxdigit(static_cast<unsigned char>(name[i]))) return false;
    }
    index = static_cast<std::uint16_t>(std::stoul(name.substr(0, 4), nullptr, 16));
    if (name.size() == 4) return true;
    const std::string rest = name.substr(7);
    if (rest.empty() || rest.size() > 2) return false;
    for (const char c : rest) {
      if (!std::isxdigit(static_cast<unsigned char>(c))) return false;
    }
    sub = static_cast<int>(std::stoul(rest, nullptr, 16));
    return true;
  }

  EdsEntry read_entry(const Section& s, std::uint16_t index, std::uint8_t sub) const {
    EdsEntry e;
    e.index = index;
    e.subindex = sub;
    e.lines.section = s.line;
    const auto need = [&](const char* key, const char* shown, const char* expected) -> const Key& {
      const Key* k = s.find(key);
      if (k == nullptr) fail(s.line, "[" + s.name + "] " + shown, "nothing", expected);
      return *k;
    };
    const Key& name = need("parametername", "ParameterName", "a ParameterName");
    e.name = name.value;
    e.lines.parameter_name = name.line;
    const Key& type = need("datatype", "DataType", "a DataType (0x0001..0x001B)");
    e.lines.data_type = type.line;
    const auto type_code = integer(s, "DataType", type, 0, 0xFFFF);
    bool known = false;
    for (const auto t : {DataType::boolean, DataType::integer8, DataType::integer16, DataType::integer32,
                         DataType::unsigned8, DataType::unsigned16, DataType::unsigned32, DataType::real32,
                         DataType::visible_string, DataType::octet_string, DataType::unicode_string,
                         DataType::domain, DataType::real64, DataType::integer64, DataType::unsigned64}) {
      if (static_cast<std::int64_t>(t) == type_code) {
        e.data_type = t;
        known = true;
      }
    }
    if (!known) fail_key(s, "DataType", type, "a CiA 301 basic data type (0x0001..0x000B, 0x000F, 0x0011, 0x0015, 0x001B)");
    const Key& access = need("accesstype", "AccessType", "an AccessType (ro, wo, rw, rwr, rww, const)");
    e.lines.access_type = access.line;
    const std::string a = lower(access.value);
    if (a == "ro") {
      e.access = AccessType::ro;
    } else if (a == "wo") {
      e.access = AccessType::wo;
    } else if (a == "rw") {
      e.access = AccessType::rw;
    } else if (a == "rwr") {
      e.access = AccessType::rwr;
    } else if (a == "rww") {
      e.access = AccessType::rww;
    } else if (a == "const") {
      e.access = AccessType::const_;
    } else {
      fail_key(s, "AccessType", access, "ro, wo, rw, rwr, rww or const");
    }
    if (const Key* k = s.find("defaultvalue")) {
      e.default_value = k->value;
      e.lines.default_value = k->line;
      if (data_type_is_integer(e.data_type) && !k->value.empty() && !evaluate_default(k->value, 0)) {
        fail_key(s, "DefaultValue", *k, "a number (or $NODEID+number) for " + std::string(data_type_name(e.data_type)));
      }
    }
    if (const Key* k = s.find("pdomapping")) {
      e.lines.pdo_mapping = k->line;
      e.pdo_mapping = integer(s, "PDOMapping", *k, 0, 1) == 1;
    }
    const auto limit = [&](const char* key, std::optional<std::int64_t>& out, int& line) {
      const Key* k = s.find(key);
      if (k == nullptr || k->value.empty()) return;
      line = k->line;
      const auto v = evaluate_default(k->value, 0);
      if (!v || !data_type_is_integer(e.data_type)) {
        fail_key(s, key, *k, "a number within " + std::string(data_type_name(e.data_type)));
      }
      out = v;
    };
    limit("lowlimit", e.low_limit, e.lines.low_limit);
    limit("highlimit", e.high_limit, e.lines.high_limit);
    if (e.low_limit && e.high_limit && *e.low_limit > *e.high_limit) {
      fail(e.lines.high_limit, "[" + s.name + "] HighLimit", std::to_string(*e.high_limit),
           "a value >= LowLimit " + std::to_string(*e.low_limit));
    }
    return e;
  }

  void read_objects(EdsFile& file) const {
    std::map<std::uint16_t, EdsObject> objects;
    std::map<std::uint16_t, std::map<int, EdsEntry>> subs;
    for (const std::string& key : order_) {
      const Section& s = sections_.at(key);
      std::uint16_t index = 0;
      int sub = -1;
      if (!object_name(key, index, sub)) continue;
      if (sub >= 0) {
        EdsEntry e = read_entry(s, index, static_cast<std::uint8_t>(sub));
        subs[index][sub] = std::move(e);
        continue;
      }
      EdsObject object;
      object.index = index;
      object.line = s.line;
      const Key* name = s.find("parametername");
      if (name == nullptr) fail(s.line, "[" + s.name + "] ParameterName", "nothing", "a ParameterName");
      object.name = name->value;
      const auto type = integer_opt(s, "objecttype", 0, 9).value_or(7);
      if (type != 2 && type != 5 && type != 6 && type != 7 && type != 8 && type != 9 && type != 0) {
        fail_key(s, "ObjectType", *s.find("objecttype"), "0x7 (VAR), 0x8 (ARRAY), 0x9 (RECORD) or 0x2 (DOMAIN)");
      }
      object.object_type = static_cast<ObjectType>(type);
      if (object.object_type == ObjectType::var || object.object_type == ObjectType::domain) {
        if (object.object_type == ObjectType::domain && s.find("datatype") == nullptr) {
          object.object_type = ObjectType::var;  // a DOMAIN object: data type DOMAIN implied
        }
        EdsEntry e = read_entry(s, index, 0);
        e.object_type = ObjectType::var;
        object.entries.push_back(std::move(e));
      } else if (object.object_type == ObjectType::array || object.object_type == ObjectType::record) {
        const Key* n = s.find("subnumber");
        const Key* compact = s.find("compactsubobj");
        if (compact != nullptr && !compact->value.empty() && parse_integer(compact->value).value_or(0) != 0) {
          // Compact storage: sub 0 is the count; subs 1..N share the object's type and access.
          const auto count = integer(s, "CompactSubObj", *compact, 1, 254);
          EdsEntry proto = read_entry(s, index, 1);
          EdsEntry zero = proto;
          zero.subindex = 0;
          zero.name = "Highest sub-index supported";
          zero.data_type = DataType::unsigned8;
          zero.access = AccessType::ro;
          zero.pdo_mapping = false;
          zero.default_value = std::to_string(count);
          zero.low_limit.reset();
          zero.high_limit.reset();
          object.entries.push_back(zero);
          for (std::int64_t i = 1; i <= count; ++i) {
            EdsEntry e = proto;
            e.subindex = static_cast<std::uint8_t>(i);
            e.name = object.name + " " + std::to_string(i);
            object.entries.push_back(e);
          }
          object.sub_number = static_cast<std::uint8_t>(count + 1);
        } else {
          if (n == nullptr) fail(s.line, "[" + s.name + "] SubNumber", "nothing", "the number of sub-indices");
          object.sub_number = static_cast<std::uint8_t>(integer(s, "SubNumber", *n, 1, 255));
        }
      }
      objects[index] = std::move(object);
    }
    for (auto& [index, entries] : subs) {
      const auto it = objects.find(index);
      const EdsEntry& first = entries.begin()->second;
      char name[8];
      std::snprintf(name, sizeof name, "%04X", unsigned{index});
      if (it == objects.end()) {
        fail(first.lines.section, "section [" + std::string(name) + "sub" + std::to_string(first.subindex) + "]",
             "no object", std::string("a section [") + name + "] first");
      }
      EdsObject& object = it->second;
      if (object.object_type != ObjectType::array && object.object_type != ObjectType::record) {
        fail(first.lines.section, "section [" + std::string(name) + "sub" + std::to_string(first.subindex) + "]",
             "a sub-index of a " + std::string(object_type_name(object.object_type)), "sub-indices only of an ARRAY or RECORD");
      }
      if (!object.entries.empty()) continue;  // compact: the generated subs stand
      for (auto& [sub, e] : entries) {
        e.object_type = ObjectType::var;
        object.entries.push_back(std::move(e));
      }
    }
    for (auto& [index, object] : objects) {
      if ((object.object_type == ObjectType::array || object.object_type == ObjectType::record) &&
          object.entries.size() != object.sub_number) {
        const Section& s = sections_.at(lower(std::string(object_section_name(index))));
        fail_key(s, "SubNumber", *s.find("subnumber"),
                 std::to_string(object.entries.size()) + ", the number of its [" + std::string(object_section_name(index)) +
                     "subN] sections");
      }
      file.objects.push_back(std::move(object));
    }
  }

  static std::string object_section_name(std::uint16_t index) {
    char name[8];
    std::snprintf(name, sizeof name, "%04X", unsigned{index});
    return name;
  }

  std::string source_;
  std::map<std::string, Section> sections_;  // by lower-case name
  std::vector<std::string> order_;           // as they appear
};

}  // namespace

std::optional<std::int64_t> EdsEntry::default_number(NodeId node) const noexcept {
  if (default_value.empty() || !data_type_is_integer(data_type)) return std::nullopt;
  return evaluate_default(default_value, node);
}

const EdsEntry* EdsObject::find(std::uint8_t subindex) const noexcept {
  for (const EdsEntry& e : entries) {
    if (e.subindex == subindex) return &e;
  }
  return nullptr;
}

const EdsObject* EdsFile::find(std::uint16_t index) const noexcept {
  const auto it = std::lower_bound(objects.begin(), objects.end(), index,
                                   [](const EdsObject& o, std::uint16_t i) { return o.index < i; });
  return it != objects.end() && it->index == index ? &*it : nullptr;
}

const EdsEntry* EdsFile::find(std::uint16_t index, std::uint8_t subindex) const noexcept {
  const EdsObject* object = find(index);
  return object != nullptr ? object->find(subindex) : nullptr;
}

std::string EdsFile::where(int line) const { return source + ":" + std::to_string(line); }

EdsFile parse_eds(std::string_view text, const std::string& source) { return Reader(text, source).read(); }

EdsFile load_eds(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::configuration, path + ": cannot read the EDS file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_eds(text.str(), path);
}

}  // namespace teleop::drivers::canopen
