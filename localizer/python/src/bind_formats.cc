// Cameras, poses, images and the query / result files.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <sstream>

#include "bindings.h"
#include "numpy_convert.h"
#include "ugs/formats/camera.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"

namespace ugs::python {
namespace {

// The Python tuple of each model: radial-tangential (k1, k2, p1, p2, k3) or,
// with the rational terms, (k1, k2, p1, p2, k3, k4, k5, k6); fisheye its own
// four, (k1, k2, k3, k4), as COLMAP's OPENCV_FISHEYE and cv::fisheye list them.
Distortion DistortionFrom(const std::vector<double>& d, const std::string& model) {
  Distortion out;
  if (model == "fisheye") {
    if (d.size() != 4) throw std::invalid_argument("distortion: a fisheye takes (k1, k2, k3, k4), got " +
                                                   std::to_string(d.size()) + " values");
    out.model = DistortionModel::kFisheye;
    out.k1 = d[0], out.k2 = d[1], out.k3 = d[2], out.k4 = d[3];
    return out;
  }
  if (model != "radial-tangential")
    throw std::invalid_argument("distortion_model: \"" + model + "\" (radial-tangential or fisheye)");
  if (d.size() != 5 && d.size() != 8)
    throw std::invalid_argument("distortion: radial-tangential takes (k1, k2, p1, p2, k3[, k4, k5, k6]), got " +
                                std::to_string(d.size()) + " values");
  out.k1 = d[0], out.k2 = d[1], out.p1 = d[2], out.p2 = d[3], out.k3 = d[4];
  if (d.size() == 8) out.k4 = d[5], out.k5 = d[6], out.k6 = d[7];
  return out;
}

std::vector<double> DistortionTuple(const Distortion& d) {
  if (d.IsFisheye()) return {d.k1, d.k2, d.k3, d.k4};
  if (d.IsRational()) return {d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6};
  return {d.k1, d.k2, d.p1, d.p2, d.k3};
}

std::string CameraRepr(const PinholeCamera& c) {
  std::ostringstream s;
  s << "ugs.Camera(width=" << c.width << ", height=" << c.height << ", fx=" << c.fx << ", fy=" << c.fy
    << ", cx=" << c.cx << ", cy=" << c.cy;
  if (!c.distortion.IsZero()) {
    s << ", distortion=(";
    const std::vector<double> d = DistortionTuple(c.distortion);
    for (std::size_t i = 0; i < d.size(); ++i) s << (i ? ", " : "") << d[i];
    s << ")";
    if (c.distortion.IsFisheye()) s << ", distortion_model='fisheye'";
  }
  return s.str() + ")";
}

std::string PoseRepr(const Rigid3d& p) {
  std::ostringstream s;
  s.precision(17);
  s << "ugs.Rigid3d(qvec=[" << p.rotation.w() << ", " << p.rotation.x() << ", " << p.rotation.y() << ", "
    << p.rotation.z() << "], tvec=[" << p.translation.x() << ", " << p.translation.y() << ", "
    << p.translation.z() << "])";
  return s.str();
}

void BindCamera(py::module_& m) {
  py::class_<PinholeCamera>(m, "Camera",
                            "A pinhole camera, cx, cy in the project's convention (the first pixel's centre at 0, "
                            "docs/conventions.md), with optional OpenCV distortion: radial-tangential (k1, k2, p1, "
                            "p2, k3[, k4, k5, k6]) or fisheye (k1, k2, k3, k4)")
      .def(py::init([](int width, int height, double fx, double fy, double cx, double cy,
                       const std::vector<double>& distortion, const std::string& distortion_model) {
             PinholeCamera c;
             c.width = width;
             c.height = height;
             c.fx = fx;
             c.fy = fy;
             c.cx = cx;
             c.cy = cy;
             c.distortion = DistortionFrom(distortion, distortion_model);
             if (std::string e = c.Validate(); !e.empty()) throw std::invalid_argument("Camera: " + e);
             return c;
           }),
           py::arg("width"), py::arg("height"), py::arg("fx"), py::arg("fy"), py::arg("cx"), py::arg("cy"),
           py::arg("distortion") = std::vector<double>{0, 0, 0, 0, 0},
           py::arg("distortion_model") = "radial-tangential")
      .def_readwrite("width", &PinholeCamera::width)
      .def_readwrite("height", &PinholeCamera::height)
      .def_readwrite("fx", &PinholeCamera::fx)
      .def_readwrite("fy", &PinholeCamera::fy)
      .def_readwrite("cx", &PinholeCamera::cx)
      .def_readwrite("cy", &PinholeCamera::cy)
      .def_property_readonly(
          "distortion", [](const PinholeCamera& c) { return DistortionTuple(c.distortion); },
          "radial-tangential: (k1, k2, p1, p2, k3), with (k4, k5, k6) when rational; fisheye: (k1, k2, k3, k4)")
      .def_property_readonly(
          "distortion_model", [](const PinholeCamera& c) { return DistortionModelName(c.distortion.model); },
          "'radial-tangential' or 'fisheye'")
      .def("K", &PinholeCamera::K, "The 3x3 intrinsic matrix")
      .def("validate", &PinholeCamera::Validate, "Empty when usable, else why not")
      .def("without_distortion", &PinholeCamera::WithoutDistortion,
           "The camera a photo undistorted to it has (the intrinsics kept, no distortion)")
      .def("scaled", &PinholeCamera::Scaled, py::arg("width"), "The camera resized to width (aspect kept)")
      .def("__repr__", &CameraRepr);
  m.def(
      "read_camera",
      [](const std::string& path) {
        const CameraJson c = ReadCameraJson(path);
        return py::make_tuple(c.camera, c.cam_from_world);
      },
      py::arg("path"), "Reads a CAMERA.json: (Camera, cam_from_world)");
}

void BindPose(py::module_& m) {
  py::class_<Rigid3d>(m, "Rigid3d",
                      "A rigid transform, x' = R x + t; poses are cam_from_world (OpenCV axes: x right, y down, z "
                      "forward)")
      .def(py::init<>())
      .def(py::init([](const Eigen::Vector4d& qvec, const Eigen::Vector3d& tvec) {
             return CamFromWorldFromUnitQuaternion(qvec, tvec);
           }),
           py::arg("qvec"), py::arg("tvec"), "qvec: unit quaternion (w, x, y, z); tvec: translation")
      .def_static(
          "from_matrix",
          [](const Eigen::Matrix4d& m) {
            const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
            if (!m.allFinite() || (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
                r.determinant() < 0 || (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12)
              throw std::invalid_argument("Rigid3d.from_matrix: not a rigid transform (rotation part not orthonormal "
                                          "with determinant 1, or last row not 0 0 0 1)");
            return Rigid3d(Eigen::Quaterniond(r), m.topRightCorner<3, 1>());
          },
          py::arg("matrix"), "From a 4x4 [R t; 0 1]")
      .def_property_readonly("qvec",
                             [](const Rigid3d& p) {
                               return Eigen::Vector4d(p.rotation.w(), p.rotation.x(), p.rotation.y(), p.rotation.z());
                             },
                             "(w, x, y, z)")
      .def_property_readonly("tvec", [](const Rigid3d& p) { return p.translation; })
      .def("matrix", &Rigid3d::ToMatrix4, "The 4x4 [R t; 0 1]")
      .def("rotation_matrix", [](const Rigid3d& p) { return p.rotation.toRotationMatrix(); })
      .def("inverse", &Rigid3d::Inverse)
      .def("__mul__", [](const Rigid3d& a, const Rigid3d& b) { return a * b; })
      .def("__mul__", [](const Rigid3d& a, const Eigen::Vector3d& x) { return Eigen::Vector3d(a * x); })
      .def("centre_in_world", &CameraCentreInWorld, "For a cam_from_world: the camera centre in the world")
      .def("__repr__", &PoseRepr);
}

void BindImages(py::module_& m) {
  m.def(
      "read_image", [](const std::string& path) { return ArrayFromImage(ReadImage(path)); }, py::arg("path"),
      "Reads a PNG, JPEG or EXR as an H x W (x C) float32 array in [0, 1] (RGB), as ugs-loc reads a query photo");
  m.def(
      "write_png", [](const std::string& path, const py::array& image) { WritePng(path, ImageFromArray(image)); },
      py::arg("path"), py::arg("image"), "Writes an H x W (x 3 or 4) array as an 8-bit PNG (floats clamped to [0, 1])");
}

void BindQueries(py::module_& m) {
  py::class_<PosePrior>(m, "PosePrior")
      .def(py::init([](const Rigid3d& p, const std::string& source) { return PosePrior{p, source}; }),
           py::arg("cam_from_world"), py::arg("source") = "")
      .def_readwrite("cam_from_world", &PosePrior::cam_from_world)
      .def_readwrite("source", &PosePrior::source);
  py::class_<Query>(m, "Query", "One query of a Q.json (docs/queries.md)")
      .def(py::init([](const std::string& name, const std::string& image_path, const PinholeCamera& camera,
                       const std::vector<PosePrior>& priors, const std::optional<Rigid3d>& ground_truth) {
             return Query{name, image_path, camera, priors, ground_truth};
           }),
           py::arg("name"), py::arg("image_path"), py::arg("camera"), py::arg("priors") = std::vector<PosePrior>{},
           py::arg("ground_truth") = std::nullopt)
      .def_readwrite("name", &Query::name)
      .def_readwrite("image_path", &Query::image_path)
      .def_readwrite("camera", &Query::camera)
      .def_readwrite("priors", &Query::priors)
      .def_readwrite("ground_truth", &Query::ground_truth)
      .def("__repr__", [](const Query& q) {
        return "ugs.Query(name='" + q.name + "', image_path='" + q.image_path + "', " +
               std::to_string(q.priors.size()) + " priors)";
      });
  m.def(
      "read_queries", [](const std::string& path) { return ReadQueries(path).queries; }, py::arg("path"),
      "Reads a Q.json: a list of Query (image paths resolved against its folder)");
  m.def(
      "write_queries",
      [](const std::string& path, const std::vector<Query>& queries) { WriteQueries(path, QuerySet{queries}); },
      py::arg("path"), py::arg("queries"));
}

void BindResults(py::module_& m) {
  py::class_<QueryResult>(m, "QueryResult", "One entry of an R.json (docs/queries.md)")
      .def(py::init<>())
      .def_readwrite("name", &QueryResult::name)
      .def_property(
          "status", [](const QueryResult& r) { return std::string(QueryStatusName(r.status)); },
          [](QueryResult& r, const std::string& s) { r.status = ParseQueryStatus(s); },
          "ok, low_confidence or failed")
      .def_readwrite("reason", &QueryResult::reason)
      .def_readwrite("cam_from_world", &QueryResult::cam_from_world)
      .def_property(
          "pose_source", [](const QueryResult& r) { return std::string(PoseSourceName(r.pose_source)); },
          [](QueryResult& r, const std::string& s) { r.pose_source = ParsePoseSource(s); },
          "prior, pnp, photometric or retrieval")
      .def_readwrite("num_inliers", &QueryResult::num_inliers)
      .def_readwrite("covariance", &QueryResult::covariance, "6x6 (rotation [rad], camera centre [m]) or None")
      .def_property(
          "stage_times",
          [](const QueryResult& r) { return StageTimesDict(r.stage_times); },
          [](QueryResult& r, const py::dict& d) {
            r.stage_times.clear();
            for (const auto& [k, v] : d) r.stage_times.push_back({py::cast<std::string>(k), py::cast<double>(v)});
          },
          "stage name -> milliseconds, in pipeline order")
      .def_readwrite("prior_index", &QueryResult::prior_index)
      .def_readwrite("score", &QueryResult::score)
      .def_readwrite("retrieved_view", &QueryResult::retrieved_view)
      .def_readwrite("render_zncc", &QueryResult::render_zncc, "ZNCC of photo and render at the pose, or None")
      .def("__repr__", [](const QueryResult& r) {
        return "ugs.QueryResult(name='" + r.name + "', status='" + QueryStatusName(r.status) + "')";
      });
  py::class_<ResultSet>(m, "ResultSet", "An R.json: the run's settings and one QueryResult per query")
      .def(py::init<>())
      .def_readwrite("config", &ResultSet::config)
      .def_readwrite("map", &ResultSet::map)
      .def_readwrite("seed", &ResultSet::seed)
      .def_readwrite("threads", &ResultSet::threads)
      .def_readwrite("total_seconds", &ResultSet::total_seconds)
      .def_readwrite("results", &ResultSet::results);
  m.def("read_results", &ReadResults, py::arg("path"), "Reads an R.json");
  m.def("write_results", &WriteResults, py::arg("path"), py::arg("results"), "Writes an R.json");
}

}  // namespace

void BindFormats(py::module_& m) {
  BindCamera(m);
  BindPose(m);
  BindImages(m);
  BindQueries(m);
  BindResults(m);
}

}  // namespace ugs::python
