// A session's suggestions: the page as an event stream, feedback (more / fewer like this),
// discarding a card.
#include "server/server_state.h"

#include <algorithm>
#include <chrono>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "core/error.h"
#include "suggest/page_merge.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

void ServerState::feedback(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  const json b = body_object(req);
  const Lib& l = lib(need_string(b, "library"));
  const std::string id = need_string(b, "id"), kind = need_string(b, "kind");
  if (kind != "more" && kind != "fewer" && kind != "clear")
    throw HttpError(400, "field 'kind' must be \"more\", \"fewer\" or \"clear\"");
  try {
    parse_suggestion_id(id, *l.sugg);
  } catch (const InputError& e) {
    throw HttpError(404, e.what());
  }
  std::lock_guard lock(s->mutex);
  auto& more = s->more_like[l.name];
  auto& fewer = s->fewer_like[l.name];
  std::erase(more, id);
  std::erase(fewer, id);
  if (kind == "more") more.push_back(id);
  if (kind == "fewer") fewer.push_back(id);
  reply_json(res, 200, state_json(*s));
}

// Discard a suggestion; the reply carries its replacement from the next lower-ranked model.
void ServerState::discard_suggestion(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  const json b = body_object(req);
  const Lib& l = lib(need_string(b, "library"));
  const std::string id = need_string(b, "id");
  try {
    parse_suggestion_id(id, *l.sugg);
  } catch (const InputError& e) {
    throw HttpError(404, e.what());
  }
  SuggestOptions so;
  int max_shown_rank = 0;
  {
    std::lock_guard lock(s->mutex);
    if (!s->query) throw HttpError(409, "no query yet");
    s->discarded.insert(l.name + "|" + id);
    int discarded_here = 0;
    for (const auto& k : s->discarded) discarded_here += k.rfind(l.name + "|", 0) == 0;
    so = suggest_options(*s, l, std::max(1, s->giving[l.name]) + discarded_here);
  }
  SuggestResult r;
  {
    Slot slot(this);
    const auto q = prepared(*s, l);
    r = suggest(*q, *l.sugg, so);
  }
  std::lock_guard lock(s->mutex);
  for (const auto& k : s->shown)
    if (k.rfind(l.name + "|", 0) == 0)
      for (const auto& sg : r.suggestions)
        if (l.name + "|" + sg.id == k) max_shown_rank = std::max(max_shown_rank, sg.model_rank);
  const Suggestion* pick = nullptr;
  for (const auto& sg : r.suggestions) {
    const std::string key = l.name + "|" + sg.id;
    if (s->shown.count(key) || s->discarded.count(key)) continue;
    const bool lower = sg.model_rank > max_shown_rank;
    if (!pick || (lower && (pick->model_rank <= max_shown_rank || sg.model_rank < pick->model_rank))) pick = &sg;
  }
  json out = {{"discarded", {{"library", l.name}, {"id", id}}}, {"replacement", nullptr}};
  if (pick) {
    s->shown.insert(l.name + "|" + pick->id);
    out["replacement"] = suggestion_json(l, *pick);
  }
  reply_json(res, 200, out);
}

namespace {

// A page request's ?libraries=a,b (default: all, each once), ?models=N (1 to 60) and
// ?lambda=L (0 to 1: the diversity of the models the cards come from, SuggestOptions::lambda).
struct PageRequest {
  std::vector<const Lib*> libraries;
  int models = 12;
  std::optional<float> lambda;  // none: the session's
};

PageRequest page_request(const ServerState& st, const httplib::Request& req) {
  PageRequest p;
  p.models = st.o.models;
  if (req.has_param("libraries") && !req.get_param_value("libraries").empty()) {
    std::stringstream ss(req.get_param_value("libraries"));
    for (std::string name; std::getline(ss, name, ',');)
      if (!name.empty()) {
        const Lib* l = &st.lib(name);
        if (std::find(p.libraries.begin(), p.libraries.end(), l) == p.libraries.end()) p.libraries.push_back(l);
      }
  } else {
    for (const auto& l : st.libs) p.libraries.push_back(l.get());
  }
  if (p.libraries.empty()) throw HttpError(400, "no library chosen");
  if (req.has_param("models")) {
    const std::string v = req.get_param_value("models");
    char* end = nullptr;
    const long n = std::strtol(v.c_str(), &end, 10);
    if (v.empty() || *end || n < 1 || n > 60) throw HttpError(400, "?models= must be a whole number from 1 to 60");
    p.models = static_cast<int>(n);
  }
  if (req.has_param("lambda")) {
    const std::string v = req.get_param_value("lambda");
    char* end = nullptr;
    const float l = std::strtof(v.c_str(), &end);
    if (v.empty() || *end || !(l >= 0 && l <= 1)) throw HttpError(400, "?lambda= must be a number from 0 to 1");
    p.lambda = l;
  }
  return p;
}

// Writes one server-sent event; throws StreamClosed when the client is gone or the server stops.
using EventWriter = std::function<void(const std::string& event, const json& data)>;

// What one library gave to a page.
struct LibraryPage {
  int suggestions = 0;
  int models_giving = 0;  // models that gave at least one suggestion (the discard route's "giving")
  std::vector<std::string> ids;   // its page in order
  std::vector<float> relevance;   // ... each card's model similarity to the query
};

// One library's part of a page: status events, a "model" event per model as it is done (its
// fresh cards), then "library-done". The shown cards' keys are added to `shown`.
LibraryPage stream_library(ServerState& st, Session& s, const Lib& l, const SuggestOptions& so, std::set<std::string>& shown,
                           const EventWriter& write) {
  write("status", {{"library", l.name}, {"message", "analyzing the query"}});
  ServerState::Slot slot(&st);  // analysis and search both hold a compute slot
  const auto q = st.prepared(s, l);
  write("status", {{"library", l.name}, {"message", "searching " + std::to_string(l.sugg->size()) + " models"}});
  const SuggestResult r = suggest(*q, *l.sugg, so, [&](const SuggestModelReport& m, const std::vector<Suggestion>& fresh) {
    json list = json::array();
    for (const auto& sg : fresh) {
      list.push_back(suggestion_json(l, sg));
      shown.insert(l.name + "|" + sg.id);
    }
    const ModelRecord& rec = l.record(m.model_index);
    write("model", {{"library", l.name}, {"model_rank", m.model_rank}, {"model_id", rec.id},
                    {"model_name", fs::path(rec.path).filename().string()}, {"class", rec.class_name},
                    {"ms", m.ms}, {"repeats", m.repeats}, {"unclear", m.unclear}, {"suggestions", list}});
  });
  LibraryPage page;
  for (const auto& m : r.models) page.models_giving += m.suggestions > 0;
  page.suggestions = static_cast<int>(r.suggestions.size());
  json ranked = json::array();
  for (const auto& sg : r.suggestions) {
    ranked.push_back(sg.id);
    page.ids.push_back(sg.id);
    page.relevance.push_back(sg.retrieval_similarity);
  }
  write("library-done", {{"library", l.name}, {"count", r.suggestions.size()}, {"ranked", ranked},
                         {"models_examined", r.models.size()}, {"seconds", r.seconds}, {"reason", r.reason}});
  return page;
}

}  // namespace

// The page as an event stream: "start", each library's events (stream_library), "done"; an
// "error" event if a library fails on the way. The session remembers what was shown, unless a
// newer page was asked for meanwhile.
void ServerState::suggestions(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  const PageRequest page = page_request(*this, req);
  std::vector<SuggestOptions> opts;
  int batch;
  {
    std::lock_guard lock(s->mutex);
    if (!s->query) throw HttpError(409, "no query yet: drop a mesh file or pick a library model first");
    if (page.lambda) s->lambda = *page.lambda;
    for (const Lib* l : page.libraries) opts.push_back(suggest_options(*s, *l, page.models));
    batch = ++s->batch;
    s->last_used = std::chrono::steady_clock::now();
  }
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Accel-Buffering", "no");
  res.set_chunked_content_provider("text/event-stream", [this, s, page, opts, batch](std::size_t, httplib::DataSink& sink) {
    const EventWriter write = [&](const std::string& ev, const json& data) {
      const std::string msg = sse(ev, data);
      if (stopping || !sink.write(msg.data(), msg.size())) throw StreamClosed{};
    };
    try {
      json names = json::array();
      for (const Lib* l : page.libraries) names.push_back(l->name);
      write("start", {{"batch", batch}, {"libraries", names}, {"models", page.models}});
      const auto t0 = std::chrono::steady_clock::now();
      int total = 0;
      std::set<std::string> shown;
      std::map<std::string, int> giving;
      std::vector<LibraryPage> pages;
      for (std::size_t k = 0; k < page.libraries.size(); ++k) {
        pages.push_back(stream_library(*this, *s, *page.libraries[k], opts[k], shown, write));
        giving[page.libraries[k]->name] = pages.back().models_giving;
        total += pages.back().suggestions;
      }
      // The libraries' pages ranked together: interleaved by relevance, each in its own order.
      std::vector<std::vector<float>> relevance;
      for (const LibraryPage& lp : pages) relevance.push_back(lp.relevance);
      json merged = json::array();
      for (const MergedCard& c : merge_pages(relevance))
        merged.push_back({{"library", page.libraries[static_cast<std::size_t>(c.library)]->name},
                          {"id", pages[static_cast<std::size_t>(c.library)].ids[static_cast<std::size_t>(c.position)]}});
      {
        std::lock_guard lock(s->mutex);
        if (s->batch == batch) {
          s->shown = shown;
          for (const auto& [n, g] : giving) s->giving[n] = g;
        }
      }
      write("done", {{"batch", batch}, {"count", total}, {"merged", merged},
                     {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()}});
    } catch (const StreamClosed&) {
      return false;
    } catch (const std::exception& e) {
      try {
        const HttpError* he = dynamic_cast<const HttpError*>(&e);
        write("error", {{"error", e.what()}, {"status", he ? he->status : 500}});
      } catch (...) {
        return false;
      }
    }
    sink.done();
    return true;
  });
}

void ServerState::register_suggestions_routes(httplib::Server& h) {
  h.Get(R"(/api/sessions/([0-9a-f]{32})/suggestions)",
        [this](const httplib::Request& req, httplib::Response& res) { suggestions(req, res); });
  h.Post(R"(/api/sessions/([0-9a-f]{32})/feedback)",
         [this](const httplib::Request& req, httplib::Response& res) { feedback(req, res); });
  h.Post(R"(/api/sessions/([0-9a-f]{32})/suggestions/discard)",
         [this](const httplib::Request& req, httplib::Response& res) { discard_suggestion(req, res); });
}

}  // namespace inspire
