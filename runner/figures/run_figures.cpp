// runner/figures/run_figures: see run_figures.hpp. The registry: one line per figure.
#include "runner/figures/run_figures.hpp"

#include <fstream>
#include <stdexcept>

namespace shpb::runner::figures {

const RunFigure& gauges_figure();        // figure_gauges.cpp (Fig. 12)
const RunFigure& faces_figure();         // figure_faces.cpp
const RunFigure& stress_figure();        // figure_stress.cpp (Fig. 14)
const RunFigure& cracks_face_figure();   // figure_cracks.cpp (Fig. 16)
const RunFigure& cracks_side_figure();   // figure_cracks.cpp (compression: the cylinder's side)
const RunFigure& static_curve_figure();  // figure_static.cpp

const std::vector<const RunFigure*>& run_figures() {
  static const std::vector<const RunFigure*> all = {
      &gauges_figure(),      &faces_figure(),       &stress_figure(),
      &cracks_face_figure(), &cracks_side_figure(), &static_curve_figure(),
  };
  return all;
}

const RunFigure* find_run_figure(const std::string& name) {
  for (const RunFigure* f : run_figures())
    if (f->name == name) return f;
  return nullptr;
}

std::vector<const RunFigure*> figures_for(const RunData& run) {
  std::vector<const RunFigure*> out;
  for (const RunFigure* f : run_figures())
    if (f->applies(run)) out.push_back(f);
  return out;
}

std::string render_run_figure(const RunFigure& figure, const RunData& run, Format format) {
  if (!figure.applies(run))
    throw std::runtime_error("figure '" + figure.name + "' does not apply to a " + run.scene_type + " run");
  Plot plot;
  figure.draw(run, plot);
  return plot.render(format, figure.wide);
}

bool write_file_whole(const std::filesystem::path& path, const std::string& bytes) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return false;
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (out && out.write(bytes.data(), static_cast<std::streamsize>(bytes.size())) && out.flush()) return true;
  }
  if (std::filesystem::is_regular_file(path, ec)) std::filesystem::remove(path, ec);  // nothing half-written left
  return false;
}

std::vector<std::filesystem::path> write_run_figures(const RunData& run, Format format,
                                                     const std::filesystem::path& out_dir) {
  // Every figure drawn before any file is written; a failed write removes what this call wrote.
  std::vector<std::pair<std::filesystem::path, std::string>> drawn;
  for (const RunFigure* f : figures_for(run))
    drawn.emplace_back(out_dir / (f->name + "." + format_name(format)), render_run_figure(*f, run, format));
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) throw std::runtime_error("cannot create " + out_dir.string() + ": " + ec.message());
  std::vector<std::filesystem::path> written;
  for (const auto& [path, bytes] : drawn) {
    if (!write_file_whole(path, bytes)) {
      for (const auto& w : written) std::filesystem::remove(w, ec);
      throw std::runtime_error("cannot write " + path.string());
    }
    written.push_back(path);
  }
  return written;
}

}  // namespace shpb::runner::figures
