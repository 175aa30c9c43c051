// cathflow/editor/file_browser.hpp — a small modal file browser (ImGui has none).
//
// open() shows a modal listing one folder (folders first, then files, optionally filtered by
// extension); click a folder to enter it, ".." to go up, a file to pick it; in Save mode a
// name field gives the new file's name. draw() returns the chosen path once, when confirmed.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cathflow::editor {

class FileBrowser {
 public:
  enum class Mode { Open, Save, Any };  // Any: a file or a folder (path params)
  void open(std::string title, Mode mode, std::filesystem::path start,
            std::vector<std::string> extensions = {});
  bool is_open() const { return open_; }
  /// Call every frame; returns the chosen path on the frame it is confirmed.
  std::optional<std::filesystem::path> draw();
  /// What the browser was opened for (the caller's tag: "open", "save_as", "param:node.p" ...).
  std::string purpose;

 private:
  void list();
  std::string title_;
  Mode mode_ = Mode::Open;
  std::filesystem::path dir_;
  std::vector<std::string> extensions_;
  std::vector<std::filesystem::directory_entry> entries_;
  std::string name_;
  std::string error_;
  bool open_ = false, request_popup_ = false;
};

}  // namespace cathflow::editor
