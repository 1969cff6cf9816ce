// runner/figures/gnuplot: see gnuplot.hpp.
#include "runner/figures/gnuplot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

extern char** environ;

namespace shpb::runner::figures {

namespace fs = std::filesystem;

Format parse_format(const std::string& name) {
  if (name == "svg") return Format::svg;
  if (name == "pdf") return Format::pdf;
  if (name == "png") return Format::png;
  throw std::invalid_argument("unknown figure format '" + name + "' (expected svg, pdf or png)");
}

std::string format_name(Format f) { return f == Format::svg ? "svg" : f == Format::pdf ? "pdf" : "png"; }

std::string format_content_type(Format f) {
  return f == Format::svg ? "image/svg+xml" : f == Format::pdf ? "application/pdf" : "image/png";
}

std::string gp_number(double v) {
  if (!std::isfinite(v)) throw std::logic_error("gp_number: a non-finite number reached a figure");
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string Plot::data_file(const std::string& name, const std::string& text) {
  std::ofstream(dir() / name, std::ios::binary) << text;
  return gp_quote((dir() / name).string());
}

namespace {

// Column width 3.5 in (page: 7 in), fonts 8 pt at that size in every format: the svg is drawn at 144 px
// per inch with fonts scaled 1.5 (shown at 96 px per inch it is the column's size), the png at 300 dpi
// (pngcairo takes points at 86 dpi: 3.5 x 8 pt). A figure's label fonts (',7') scale the same way.
std::string terminal(Format format, bool wide, double height_in) {
  const double w_in = wide ? 7.0 : 3.5, h_in = height_in > 0 ? height_in : wide ? 3.4 : 2.6;
  char buf[160];
  switch (format) {
    case Format::svg:
      std::snprintf(buf, sizeof buf,
                    "set terminal svg size %d,%d dynamic font 'Helvetica,8' fontscale 1.5 linewidth 1.2",
                    static_cast<int>(w_in * 144), static_cast<int>(h_in * 144));
      break;
    case Format::pdf:
      std::snprintf(buf, sizeof buf, "set terminal pdfcairo size %.2fin,%.2fin font 'Helvetica,8' linewidth 1.5", w_in,
                    h_in);
      break;
    case Format::png:
      std::snprintf(buf, sizeof buf, "set terminal pngcairo size %d,%d font 'Helvetica,8' fontscale 3.5 linewidth 3",
                    static_cast<int>(w_in * 300), static_cast<int>(h_in * 300));
      break;
  }
  return buf;
}

}  // namespace

std::string Plot::render(Format format, bool wide, double height_in) const {
  const fs::path out = dir() / ("figure." + format_name(format));
  {
    std::ofstream gp(dir() / "figure.gp");
    gp << terminal(format, wide, height_in) << "\nset output " << gp_quote(out.string()) << "\n" << script;
  }
  const std::string script_path = (dir() / "figure.gp").string();
  if (const char* keep = std::getenv("SHPB_FIGURE_SCRIPT"); keep && *keep) {  // debugging: the last script drawn,
    fs::copy_file(script_path, keep, fs::copy_options::overwrite_existing);   // its data files as KEEP.NAME
    for (const auto& e : fs::directory_iterator(dir()))
      if (e.path().extension() == ".dat")
        fs::copy_file(e.path(), std::string(keep) + "." + e.path().filename().string(),
                      fs::copy_options::overwrite_existing);
  }
  std::vector<char*> argv = {const_cast<char*>("gnuplot"), const_cast<char*>(script_path.c_str()), nullptr};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, (dir() / "gnuplot.err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("gnuplot not found on PATH: figures need it (Debian: apt install gnuplot-nox)");
  int status = 0;
  waitpid(pid, &status, 0);
  std::stringstream bytes;
  bytes << std::ifstream(out, std::ios::binary).rdbuf();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || bytes.str().empty()) {
    std::stringstream e;
    e << std::ifstream(dir() / "gnuplot.err").rdbuf();
    if (WIFEXITED(status) && WEXITSTATUS(status) == 127)
      throw std::runtime_error("gnuplot not found on PATH: figures need it (Debian: apt install gnuplot-nox)");
    throw std::runtime_error("gnuplot failed: " + e.str());
  }
  return bytes.str();
}

}  // namespace shpb::runner::figures
