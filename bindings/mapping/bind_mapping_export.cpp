// Python bindings of the mapping module's export part: GeoTIFF, PNG, native map files.
#include "bind_common.hpp"
#include "sylva/mapping/map_export.hpp"
#include "sylva/mapping/map_file.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mapping;

void bind_mapping_export(py::module_& m) {
  py::class_<GeoTiffOptions>(m, "GeoTiffOptions")
      .def(py::init<>())
      .def_readwrite("height_layers", &GeoTiffOptions::height_layers)
      .def_readwrite("compress", &GeoTiffOptions::compress);
  m.def("write_geotiff",
        [](const GridMap& g, const std::string& layer, const std::string& path, const GeoTiffOptions& o) {
          writeGeoTiff(g, layer, path, o);
        },
        py::arg("map"), py::arg("layer"), py::arg("path"), py::arg("options") = GeoTiffOptions(),
        py::call_guard<py::gil_scoped_release>(),
        "Float32 GeoTIFF, NaN nodata, north-up, in the source coordinates (min corner + geo origin).");
  m.def("write_geotiff",
        [](const GridMap& g, const std::vector<std::string>& layers, const std::string& path,
           const GeoTiffOptions& o) { writeGeoTiff(g, layers, path, o); },
        py::arg("map"), py::arg("layers"), py::arg("path"), py::arg("options") = GeoTiffOptions(),
        py::call_guard<py::gil_scoped_release>(), "One band per layer.");
  m.def("read_geotiff", &readGeoTiff, py::arg("path"), py::call_guard<py::gil_scoped_release>(),
        "Reads a north-up raster GDAL opens into a GridMap (bands as layers named by their descriptions); "
        "OSError on failure.");

  py::class_<RasterInfo>(m, "RasterInfo")
      .def_readonly("width", &RasterInfo::width)
      .def_readonly("height", &RasterInfo::height)
      .def_readonly("bands", &RasterInfo::bands)
      .def_readonly("geotransform", &RasterInfo::geotransform)
      .def_readonly("crs_wkt", &RasterInfo::crs_wkt)
      .def_readonly("band_names", &RasterInfo::band_names)
      .def_readonly("nodata", &RasterInfo::nodata)
      .def_readonly("driver", &RasterInfo::driver);
  m.def("read_raster_info", &readRasterInfo, py::arg("path"));

  py::class_<PngOptions>(m, "PngOptions")
      .def(py::init<>())
      .def_readwrite("colormap", &PngOptions::colormap)
      .def_readwrite("min", &PngOptions::min)
      .def_readwrite("max", &PngOptions::max)
      .def_readwrite("colour_bar", &PngOptions::colour_bar)
      .def_readwrite("scale", &PngOptions::scale);
  m.def("write_png",
        [](const GridMap& g, const std::string& layer, const std::string& path, const PngOptions* options,
           std::optional<std::string> colormap, std::optional<double> min, std::optional<double> max,
           std::optional<bool> colour_bar, std::optional<int> scale) {
          PngOptions o = options != nullptr ? *options : PngOptions();
          if (colormap) o.colormap = *colormap;
          if (min) o.min = *min;
          if (max) o.max = *max;
          if (colour_bar) o.colour_bar = *colour_bar;
          if (scale) o.scale = *scale;
          writePng(g, layer, path, o);
        },
        py::arg("map"), py::arg("layer"), py::arg("path"), py::arg("options") = nullptr, py::kw_only(),
        py::arg("colormap") = py::none(), py::arg("min") = py::none(), py::arg("max") = py::none(),
        py::arg("colour_bar") = py::none(), py::arg("scale") = py::none(),
        "Colour-mapped RGBA PNG with a colour bar; keyword arguments override the options.");
  m.def("png_colour_bar_width", &pngColourBarWidth);

  m.def("save_map", &saveMap, py::arg("map"), py::arg("path"), "Native map file, every layer bit-exact.");
  m.def("load_map", &loadMap, py::arg("path"), "Loads a native map file (OSError on truncation/corruption).");
  m.attr("MAP_FILE_VERSION") = kMapFileVersion;
}
