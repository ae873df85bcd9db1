#include "server/session.h"

namespace inspire {

namespace {
constexpr std::size_t kMaxUndo = 100;
}

void Session::checkpoint() {
  undo.push_back(parts);
  if (undo.size() > kMaxUndo) undo.erase(undo.begin());
  redo.clear();
  ++state_version;
}

bool Session::undo_step() {
  if (undo.empty()) return false;
  redo.push_back(std::move(parts));
  parts = std::move(undo.back());
  undo.pop_back();
  ++state_version;
  return true;
}

bool Session::redo_step() {
  if (redo.empty()) return false;
  undo.push_back(std::move(parts));
  parts = std::move(redo.back());
  redo.pop_back();
  ++state_version;
  return true;
}

void Session::reset_for_query() {
  parts.clear();
  undo.clear();
  redo.clear();
  more_like.clear();
  fewer_like.clear();
  discarded.clear();
  shown.clear();
  giving.clear();
  ++query_version;
  ++state_version;
}

}  // namespace inspire
