// cathflow/editor/file_browser.cpp — the modal file browser.
#include "editor/file_browser.hpp"

#include <imgui.h>
#include <imgui_stdlib.h>

#include <algorithm>

namespace cathflow::editor {

namespace fs = std::filesystem;

void FileBrowser::open(std::string title, Mode mode, fs::path start,
                       std::vector<std::string> extensions) {
  title_ = std::move(title);
  mode_ = mode;
  extensions_ = std::move(extensions);
  std::error_code ec;
  if (start.empty()) start = fs::current_path(ec);
  if (fs::is_regular_file(start, ec) || (!fs::exists(start, ec) && start.has_filename())) {
    name_ = start.filename().string();
    start = start.parent_path();
  } else {
    name_.clear();
  }
  if (start.empty() || !fs::is_directory(start, ec)) start = fs::current_path(ec);
  dir_ = fs::absolute(start, ec);
  error_.clear();
  open_ = true;
  request_popup_ = true;
  list();
}

void FileBrowser::list() {
  entries_.clear();
  std::error_code ec;
  for (fs::directory_iterator it(dir_, fs::directory_options::skip_permission_denied, ec), end;
       !ec && it != end; it.increment(ec)) {
    const auto name = it->path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    std::error_code e2;
    if (!it->is_directory(e2) && !extensions_.empty()) {
      const auto ext = it->path().extension().string();
      if (std::find(extensions_.begin(), extensions_.end(), ext) == extensions_.end()) continue;
    }
    entries_.push_back(*it);
  }
  if (ec) error_ = dir_.string() + ": " + ec.message();
  std::sort(entries_.begin(), entries_.end(), [](const auto& a, const auto& b) {
    std::error_code e;
    const bool da = a.is_directory(e), db = b.is_directory(e);
    if (da != db) return da;
    return a.path().filename() < b.path().filename();
  });
}

std::optional<fs::path> FileBrowser::draw() {
  if (!open_) return std::nullopt;
  if (request_popup_) {
    ImGui::OpenPopup(title_.c_str());
    request_popup_ = false;
  }
  std::optional<fs::path> chosen;
  ImGui::SetNextWindowSize({620, 440}, ImGuiCond_Appearing);
  if (ImGui::BeginPopupModal(title_.c_str(), nullptr)) {
    ImGui::TextUnformatted(dir_.string().c_str());
    if (!error_.empty()) ImGui::TextColored({1, 0.4f, 0.4f, 1}, "%s", error_.c_str());
    ImGui::BeginChild("entries", {0, -ImGui::GetFrameHeightWithSpacing() * 2}, true);
    if (dir_.has_parent_path() && dir_ != dir_.root_path() && ImGui::Selectable("../")) {
      dir_ = dir_.parent_path();
      list();
    }
    for (const auto& e : entries_) {
      std::error_code ec;
      const bool is_dir = e.is_directory(ec);
      const std::string label = e.path().filename().string() + (is_dir ? "/" : "");
      const bool selected = !is_dir && name_ == e.path().filename().string();
      if (ImGui::Selectable(label.c_str(), selected, ImGuiSelectableFlags_AllowDoubleClick)) {
        if (is_dir) {
          if (mode_ == Mode::Any && !ImGui::IsMouseDoubleClicked(0)) {
            name_ = e.path().filename().string();
          } else {
            dir_ = e.path();
            name_.clear();
            list();
            break;
          }
        } else {
          name_ = e.path().filename().string();
          if (ImGui::IsMouseDoubleClicked(0)) chosen = dir_ / name_;
        }
      }
    }
    ImGui::EndChild();
    ImGui::SetNextItemWidth(-200);
    ImGui::InputText("##name", &name_);
    ImGui::SameLine();
    const bool ok_enabled = !name_.empty() || mode_ == Mode::Any;
    if (!ok_enabled) ImGui::BeginDisabled();
    if (ImGui::Button(mode_ == Mode::Save ? "Save" : "Choose", {90, 0}))
      chosen = name_.empty() ? dir_ : dir_ / name_;
    if (!ok_enabled) ImGui::EndDisabled();
    ImGui::SameLine();
    if (ImGui::Button("Cancel", {90, 0})) {
      open_ = false;
      ImGui::CloseCurrentPopup();
    }
    if (chosen) {
      if (mode_ == Mode::Open) {
        std::error_code ec;
        if (!fs::is_regular_file(*chosen, ec)) {
          error_ = chosen->string() + ": not a file";
          chosen.reset();
        }
      }
      if (chosen) {
        open_ = false;
        ImGui::CloseCurrentPopup();
      }
    }
    ImGui::EndPopup();
  } else {
    open_ = false;
  }
  return chosen;
}

}  // namespace cathflow::editor
