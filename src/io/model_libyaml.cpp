// YAML as node events (model_events.hpp), from libyaml's event parser (yaml_parser_parse):
// one document, no tree. Aliases are replayed from a recording of their anchored node (its
// events and scalars copied once); an alias of a node that is still open (a cycle) is an
// error, and replays are bounded so that an alias bomb stops with an error instead of filling
// memory or time.
#include <fmt/format.h>
#include <yaml.h>

#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include "io/model_events.hpp"
#include "musel/error.hpp"

namespace musel::detail {

namespace {

// Replayed events past this many (beyond the document's own) are refused.
constexpr std::size_t max_replayed = 1'000'000;

struct stored_event {
  node_kind kind;
  scalar_style style;
  bool null;
  text_pos pos;
  std::size_t text_begin, text_size;  // in the recording's text
  std::size_t tag_begin, tag_size;
  int alias = -1;  // an alias inside the recording: the recording it refers to
};

struct recording {
  std::vector<stored_event> events;
  std::string text;
  bool closed = false;
};

text_pos position(const yaml_mark_t& m) {
  return {static_cast<int>(m.line) + 1, static_cast<int>(m.column) + 1};
}

bool plain_null(std::string_view s) {
  return s.empty() || s == "~" || s == "null" || s == "Null" || s == "NULL";
}

int read_handler(void* data, unsigned char* buffer, size_t size, size_t* size_read) {
  auto* in = static_cast<byte_input*>(data);
  *size_read = in->read(reinterpret_cast<char*>(buffer), size);
  return 1;
}

class yaml_source final : public event_source {
 public:
  explicit yaml_source(byte_input& in) {
    if (!yaml_parser_initialize(&parser_)) throw std::bad_alloc();
    if (in.in_memory()) {
      yaml_parser_set_input_string(
          &parser_, reinterpret_cast<const unsigned char*>(in.text().data()), in.text().size());
    } else {
      yaml_parser_set_input(&parser_, read_handler, &in);
    }
  }
  ~yaml_source() override {
    if (have_event_) yaml_event_delete(&event_);
    yaml_parser_delete(&parser_);
  }
  yaml_source(const yaml_source&) = delete;
  yaml_source& operator=(const yaml_source&) = delete;

  void next(node_event& e) override {
    e.style = scalar_style::plain;
    e.null = false;
    e.tag = {};
    e.text = {};
    if (!replays_.empty()) return replay(e);
    for (;;) {
      parse();
      const yaml_event_t& y = event_;
      e.pos = position(y.start_mark);
      switch (y.type) {
        case YAML_STREAM_START_EVENT:
          continue;
        case YAML_DOCUMENT_START_EVENT:
          if (documents_++ > 0)
            throw syntax_error{e.pos,
                               "unexpected text after the end of the YAML document (a model "
                               "file holds one document)"};
          continue;
        case YAML_DOCUMENT_END_EVENT:
          root_done_ = true;
          continue;
        case YAML_STREAM_END_EVENT:
          e.kind = node_kind::end;
          return;
        case YAML_MAPPING_START_EVENT:
        case YAML_SEQUENCE_START_EVENT: {
          const bool map = y.type == YAML_MAPPING_START_EVENT;
          if (depth_ >= max_nesting)
            throw syntax_error{
                e.pos, fmt::format("malformed YAML: nesting deeper than {} levels", max_nesting)};
          ++depth_;
          e.kind = map ? node_kind::map : node_kind::seq;
          const yaml_char_t* anchor =
              map ? y.data.mapping_start.anchor : y.data.sequence_start.anchor;
          if (anchor) start_recording(anchor, e);
          record(e, -1);
          return;
        }
        case YAML_MAPPING_END_EVENT:
        case YAML_SEQUENCE_END_EVENT:
          --depth_;
          e.kind = y.type == YAML_MAPPING_END_EVENT ? node_kind::map_end : node_kind::seq_end;
          record(e, -1);
          close_recordings();
          return;
        case YAML_SCALAR_EVENT: {
          const auto& s = y.data.scalar;
          e.kind = node_kind::scalar;
          e.text = std::string_view(reinterpret_cast<const char*>(s.value), s.length);
          if (s.tag && !(s.plain_implicit && s.style == YAML_PLAIN_SCALAR_STYLE)) {
            // libyaml gives "!" for quoted scalars without a tag of their own.
            if (std::strcmp(reinterpret_cast<const char*>(s.tag), "!") == 0) {
              e.style = scalar_style::quoted;
            } else {
              e.style = scalar_style::tagged;
              e.tag = reinterpret_cast<const char*>(s.tag);
            }
          } else if (s.style != YAML_PLAIN_SCALAR_STYLE) {
            e.style = scalar_style::quoted;
          } else {
            e.null = plain_null(e.text);
          }
          if (s.anchor) {
            start_recording(s.anchor, e);
            record(e, -1);
            close_recordings();
          } else {
            record(e, -1);
          }
          return;
        }
        case YAML_ALIAS_EVENT: {
          const std::string name = reinterpret_cast<const char*>(y.data.alias.anchor);
          auto it = anchors_.find(name);
          if (it == anchors_.end())
            throw syntax_error{e.pos, fmt::format("malformed YAML: alias *{} refers to no anchor",
                                                  quote_for_message(name))};
          if (!recordings_[it->second].closed)
            throw syntax_error{e.pos,
                               fmt::format("alias *{} refers to a node that contains it (cyclic "
                                           "aliases are not supported)",
                                           name)};
          // Recorded as an alias, so that a recording holding it does not copy its expansion.
          node_event dummy;
          dummy.pos = e.pos;
          record(dummy, it->second);
          replays_.push_back({it->second, 0});
          return replay(e);
        }
        default:
          continue;
      }
    }
  }

 private:
  void parse() {
    if (have_event_) yaml_event_delete(&event_);
    have_event_ = false;
    if (!yaml_parser_parse(&parser_, &event_)) {
      const text_pos at = position(parser_.problem_mark);
      if (root_done_ ||
          (documents_ > 0 && depth_ == 0 && parser_.context == nullptr && parser_.problem &&
           std::strstr(parser_.problem, "did not find expected <document start>")))
        throw syntax_error{at,
                           "unexpected text after the end of the YAML document (a model file "
                           "holds one document)"};
      std::string message = "malformed YAML: ";
      message += parser_.problem ? parser_.problem : "cannot parse";
      if (parser_.context) {
        const text_pos c = position(parser_.context_mark);
        message += fmt::format(" ({} that starts at line {}, column {})", parser_.context, c.line,
                               c.column);
      }
      throw syntax_error{at, message};
    }
    have_event_ = true;
    ++parsed_;
  }

  void start_recording(const yaml_char_t* anchor, const node_event& e) {
    anchors_[reinterpret_cast<const char*>(anchor)] = static_cast<int>(recordings_.size());
    recordings_.push_back({});
    open_.push_back(
        {static_cast<int>(recordings_.size()) - 1, depth_ - (e.kind == node_kind::scalar ? 0 : 1)});
  }

  // Appends e to every open recording (the scalar's text and tag copied).
  void record(const node_event& e, int alias) {
    for (const auto& o : open_) {
      recording& r = recordings_[o.recording];
      stored_event s{e.kind, e.style, e.null, e.pos, r.text.size(), e.text.size(), 0, 0, alias};
      r.text.append(e.text);
      s.tag_begin = r.text.size();
      s.tag_size = e.tag.size();
      r.text.append(e.tag);
      r.events.push_back(s);
    }
  }

  // Closes the recordings whose node has just ended.
  void close_recordings() {
    while (!open_.empty() && open_.back().depth == depth_) {
      recordings_[open_.back().recording].closed = true;
      open_.pop_back();
    }
  }

  void replay(node_event& e) {
    for (;;) {
      cursor& c = replays_.back();
      const recording& r = recordings_[c.recording];
      if (c.index == r.events.size()) {
        replays_.pop_back();
        if (replays_.empty()) return next(e);
        continue;
      }
      const stored_event& s = r.events[c.index++];
      if (++replayed_ > max_replayed + parsed_)
        throw syntax_error{s.pos, fmt::format("aliases expand to more than {} nodes; refusing "
                                              "to go on (an alias bomb?)",
                                              max_replayed)};
      if (s.alias >= 0) {
        replays_.push_back({s.alias, 0});
        continue;
      }
      e.kind = s.kind;
      e.style = s.style;
      e.null = s.null;
      e.pos = s.pos;
      e.text = std::string_view(r.text).substr(s.text_begin, s.text_size);
      e.tag = std::string_view(r.text).substr(s.tag_begin, s.tag_size);
      return;
    }
  }

  struct open_recording {
    int recording;
    std::size_t depth;  // the nesting depth outside the anchored node
  };
  struct cursor {
    int recording;
    std::size_t index;
  };

  yaml_parser_t parser_{};
  yaml_event_t event_{};
  bool have_event_ = false;
  int documents_ = 0;
  bool root_done_ = false;
  std::size_t depth_ = 0;
  std::size_t parsed_ = 0, replayed_ = 0;
  std::vector<recording> recordings_;
  std::unordered_map<std::string, int> anchors_;
  std::vector<open_recording> open_;
  std::vector<cursor> replays_;
};

}  // namespace

std::unique_ptr<event_source> yaml_events(byte_input& in) {
  return std::make_unique<yaml_source>(in);
}

}  // namespace musel::detail
