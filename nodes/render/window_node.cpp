// render.Window — shows frames (Image2D) in a GLFW window: the procedure view outside the
// editor.
//
// Threading: GLFW wants every call (init, window, events, swaps) on one thread, and on Linux/X11
// that need not be the process's main thread. TBB calls process() on any worker, so the node
// owns one display thread that creates the window, pumps its events (so it stays responsive
// between frames) and draws the newest image; process() only hands the image over (frames that
// arrive faster than the display are replaced, never queued). With `echo`, process() waits until
// its frame is on screen and emits what the window's back buffer holds (for tests and screen
// recording). Closing the window stops the display only (a warning), never the run.
// Without a display (no DISPLAY, e.g. CI without Xvfb) the node fails with a clear message.
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "core/graph/node.hpp"
#include "core/types/image.hpp"
#include "nodes/render/gl.hpp"

namespace cathflow::render {
namespace {

const char* const kBlitFs = R"(#version 330 core
in vec2 uv;
uniform sampler2D img;
uniform vec2 scale;  // fraction of the window the image covers
out vec4 frag;
void main() {
  vec2 p = (uv - 0.5) / scale + 0.5;
  if (p.x < 0.0 || p.x > 1.0 || p.y < 0.0 || p.y > 1.0) { frag = vec4(0, 0, 0, 1); return; }
  frag = vec4(texture(img, vec2(p.x, 1.0 - p.y)).rgb, 1.0);
})";

class Window final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("render.Window",
                    "Shows each image in a window (GLFW, OpenGL 3.3), scaled to fit with its "
                    "aspect ratio kept. A display thread owned by the node pumps the window's "
                    "events and draws the newest image; images that arrive faster than the "
                    "screen refreshes replace each other. Needs a display (X11; under CI use "
                    "xvfb-run). Closing the window stops the display, not the run.")
        .input("image", "Image2D", "frames to show (1, 3 or 4 channels, 8 bit)")
        .output("shown", "Image2D",
                "with echo on: the window's contents after each frame (RGB), else nothing")
        .param(ParamDecl::string("title", "cathflow", "window title"))
        .param(ParamDecl::integer("width", 0,
                                  "window width, 0 = the first image's (at most "
                                  "1600)")
                   .range(0, 8192)
                   .with_unit("px"))
        .param(ParamDecl::integer("height", 0,
                                  "window height, 0 = the first image's (at most "
                                  "1000)")
                   .range(0, 8192)
                   .with_unit("px"))
        .param(ParamDecl::boolean("vsync", false, "wait for the display's refresh on each swap"))
        .param(ParamDecl::boolean("echo", false,
                                  "wait until each frame is on screen and emit the window's "
                                  "contents on 'shown'"));
  }
  void configure(const Params& p) override {
    title_ = p.get_string("title");
    req_w_ = static_cast<int>(p.get_int("width"));
    req_h_ = static_cast<int>(p.get_int("height"));
    vsync_ = p.get_bool("vsync");
    echo_ = p.get_bool("echo");
  }
  ~Window() override { stop(); }

  void process(Context& ctx) override {
    auto img = ctx.in<Image2D>("image");
    if (img->width <= 0 || img->height <= 0 ||
        (img->channels != 1 && img->channels != 3 && img->channels != 4) ||
        img->pixels.size() != static_cast<std::size_t>(img->width) * img->height * img->channels)
      throw std::runtime_error("image " + std::to_string(ctx.input(0).seq) +
                               ": expected width x height x (1, 3 or 4) bytes, found " +
                               std::to_string(img->width) + "x" + std::to_string(img->height) +
                               "x" + std::to_string(img->channels) + " with " +
                               std::to_string(img->pixels.size()) + " bytes");
    if (!thread_.joinable()) start(*img);
    std::unique_lock<std::mutex> lk(m_);
    if (!error_.empty()) throw std::runtime_error(error_);
    if (closed_) {
      if (!warned_closed_) ctx.warn("the window was closed: frames are no longer shown");
      warned_closed_ = true;
      return;
    }
    pending_ = img;
    const std::uint64_t ticket = ++posted_;
    cv_.notify_all();
    if (!echo_) return;
    cv_.wait_for(lk, std::chrono::seconds(10),
                 [&] { return shown_ >= ticket || closed_ || !error_.empty(); });
    if (!error_.empty()) throw std::runtime_error(error_);
    if (shown_ >= ticket && screenshot_)
      ctx.emit("shown", std::shared_ptr<const Image2D>(screenshot_));
  }

  void finish(Context&) override { stop(); }

 private:
  void start(const Image2D& first) {
    int w = req_w_ > 0 ? req_w_ : std::min(first.width, 1600);
    int h = req_h_ > 0 ? req_h_ : std::min(first.height, 1000);
    if (req_w_ == 0 && req_h_ == 0) {  // keep the aspect when shrinking to the limits
      const double k = std::min(1600.0 / first.width, 1000.0 / first.height);
      if (k < 1) {
        w = std::max(1, static_cast<int>(first.width * k));
        h = std::max(1, static_cast<int>(first.height * k));
      }
    }
    std::unique_lock<std::mutex> lk(m_);
    thread_ = std::thread([this, w, h] { run(w, h); });
    cv_.wait(lk, [&] { return started_ || !error_.empty(); });
    if (!error_.empty()) throw std::runtime_error(error_);
  }

  void stop() {
    {
      std::lock_guard<std::mutex> lk(m_);
      quit_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

  void fail(std::string msg) {
    std::lock_guard<std::mutex> lk(m_);
    error_ = std::move(msg);
    cv_.notify_all();
  }

  void run(int w, int h) {
    if (!glfwInit()) {
      const char* d = std::getenv("DISPLAY");
      fail(std::string("render.Window: cannot open a display (DISPLAY=") + (d ? d : "unset") +
           "); run with a display, under `xvfb-run -a`, or write frames with render.ImageWriter "
           "/ render.VideoWriter instead");
      return;
    }
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    GLFWwindow* win = glfwCreateWindow(w, h, title_.c_str(), nullptr, nullptr);
    if (!win) {
      glfwTerminate();
      fail("render.Window: cannot create a " + std::to_string(w) + "x" + std::to_string(h) +
           " OpenGL 3.3 window");
      return;
    }
    glfwMakeContextCurrent(win);
    glfwSwapInterval(vsync_ ? 1 : 0);
    {
      std::unique_ptr<Program> prog;
      std::unique_ptr<FullscreenPass> quad;
      GLuint tex = 0;
      try {
        prog = std::make_unique<Program>(kFullscreenVertexShader, kBlitFs, "window blit");
        quad = std::make_unique<FullscreenPass>();
      } catch (const std::exception& e) {
        fail(std::string("render.Window: ") + e.what());
      }
      glGenTextures(1, &tex);
      {
        std::lock_guard<std::mutex> lk(m_);
        started_ = true;
      }
      cv_.notify_all();
      std::shared_ptr<const Image2D> cur;
      std::uint64_t cur_ticket = 0;
      while (prog) {
        std::shared_ptr<const Image2D> next;
        std::uint64_t ticket = 0;
        {
          std::unique_lock<std::mutex> lk(m_);
          cv_.wait_for(lk, std::chrono::milliseconds(15), [&] { return quit_ || pending_; });
          if (quit_) break;
          next = std::move(pending_);
          pending_.reset();
          ticket = posted_;
        }
        glfwPollEvents();
        if (glfwWindowShouldClose(win)) {
          std::lock_guard<std::mutex> lk(m_);
          closed_ = true;
          cv_.notify_all();
          break;
        }
        if (next) {
          cur = next;
          cur_ticket = ticket;
          glBindTexture(GL_TEXTURE_2D, tex);
          glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
          const GLenum fmt = cur->channels == 1 ? GL_RED : cur->channels == 3 ? GL_RGB : GL_RGBA;
          glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, cur->width, cur->height, 0, fmt,
                       GL_UNSIGNED_BYTE, cur->pixels.data());
          glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
          glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
          if (cur->channels == 1) {
            const GLint sw[4] = {GL_RED, GL_RED, GL_RED, GL_ONE};
            glTexParameteriv(GL_TEXTURE_2D, GL_TEXTURE_SWIZZLE_RGBA, sw);
          }
        }
        if (!cur) continue;
        int fw = 0, fh = 0;
        glfwGetFramebufferSize(win, &fw, &fh);
        if (fw <= 0 || fh <= 0) continue;  // minimised
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
        glViewport(0, 0, fw, fh);
        const double k =
            std::min(static_cast<double>(fw) / cur->width, static_cast<double>(fh) / cur->height);
        prog->use();
        glActiveTexture(GL_TEXTURE0);
        glBindTexture(GL_TEXTURE_2D, tex);
        glUniform1i(prog->uniform("img"), 0);
        glUniform2f(prog->uniform("scale"), static_cast<float>(k * cur->width / fw),
                    static_cast<float>(k * cur->height / fh));
        quad->draw();
        std::shared_ptr<Image2D> shot;
        if (echo_ && next) {
          glReadBuffer(GL_BACK);
          shot = std::make_shared<Image2D>(read_rgb(fw, fh));
        }
        glfwSwapBuffers(win);
        if (next) {
          std::lock_guard<std::mutex> lk(m_);
          shown_ = cur_ticket;
          if (shot) screenshot_ = shot;
          cv_.notify_all();
        }
      }
      glDeleteTextures(1, &tex);
      prog.reset();
      quad.reset();
    }
    glfwMakeContextCurrent(nullptr);
    glfwDestroyWindow(win);
    glfwTerminate();
  }

  std::string title_ = "cathflow";
  int req_w_ = 0, req_h_ = 0;
  bool vsync_ = false, echo_ = false;
  std::thread thread_;
  std::mutex m_;
  std::condition_variable cv_;
  bool started_ = false, quit_ = false, closed_ = false, warned_closed_ = false;
  std::string error_;
  std::shared_ptr<const Image2D> pending_;
  std::shared_ptr<const Image2D> screenshot_;
  std::uint64_t posted_ = 0, shown_ = 0;
};
CATHFLOW_REGISTER_NODE(Window);

}  // namespace
}  // namespace cathflow::render
