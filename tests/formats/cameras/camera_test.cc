#include "ugs/formats/camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace ugs {
namespace {

PinholeCamera FoxCamera() {
  PinholeCamera camera;
  camera.width = 1080;
  camera.height = 1920;
  camera.fx = 1375.52;
  camera.fy = 1374.49;
  camera.cx = 554.058;
  camera.cy = 964.768;
  camera.distortion = {0.0578421, -0.0805099, -0.000980296, 0.00015575, 0};
  return camera;
}

// Strong barrel distortion with every coefficient in use.
PinholeCamera StrongCamera() {
  PinholeCamera camera;
  camera.width = 1280;
  camera.height = 720;
  camera.fx = 800;
  camera.fy = 820;
  camera.cx = 639.3;
  camera.cy = 359.7;
  camera.distortion = {-0.28, 0.09, 0.0015, -0.0012, -0.012};
  return camera;
}

struct ProjectCase {
  double x, y, z, u, v;
};
struct UndistortCase {
  double u, v, x, y;
};

// Reference values from OpenCV 4.6 for the two cameras above:
// cv::projectPoints(points, rvec 0, tvec 0, K, {k1, k2, p1, p2, k3}) and
// cv::undistortPoints(pixels, K, D, noArray(), noArray(),
//   TermCriteria(COUNT | EPS, 10000, 1e-13)) on random points (std::mt19937
// seed 7), tabulated (distortion_models_test.cc calls OpenCV itself for the
// rational and fisheye models).
constexpr ProjectCase kFoxProjected[] = {
    {-0.63105256258796028, 2.9658794251304155, 4.9331119618117834, 376.57121652939003,
     1798.1832910670546},
    {-1.2730789563559384, -2.7857068322101393, 9.3839057028776907, 366.3891151129377,
     554.23156624434796},
    {-0.12486047574620589, -1.3337327661389606, 2.191496987191925, 474.86282664399806,
     118.09779834262702},
    {2.8123561232942831, -2.2949862665926704, 10.79141342983295, 914.71241657184646,
     670.54839401096024},
    {1.0055162479454378, 1.7682656043021552, 8.162375034631312, 724.01111631849005,
     1263.3107258947605},
    {-1.5274463473594835, 7.5781536888573262, 14.03361582097995, 403.05438786528475,
     1713.2980303594363},
    {0.99592881814868295, -1.7318965426660911, 5.62038362088113, 799.45525051821221,
     538.22434908702735},
    {-3.9386644066568435, 6.2509261604400033, 17.100244412554318, 234.99500783657754,
     1470.5752156238614},
    {-0.67925564209541966, -2.7239818954041093, 18.783772092947736, 504.24560703100076,
     765.10838081534871},
    {-1.6188237511212018, -3.7524285538433988, 7.4707671928063482, 252.7801463257673,
     266.37809517173275},
    {0.79635908515837683, 5.62281303434996, 9.9114196674187092, 665.6676353428511,
     1751.2759556585395},
    {-1.1529640092909623, -0.49099329826514576, 7.3007493787001181, 336.46363066354604,
     872.13176557135239},
};

constexpr UndistortCase kFoxUndistorted[] = {
    {1033.5889129187844, 344.6080620285486, 0.34469704330321216, -0.44587365211052565},
    {153.9902886473254, 160.25203935376791, -0.28770221854406003, -0.57845415936092881},
    {590.46669895938066, 595.29153809937782, 0.026344661742335872, -0.26758997852910699},
    {305.05458248321293, 1767.3866091770362, -0.17943268856487263, 0.57897702549849706},
    {467.57619422775724, 803.59512254069159, -0.06279908237151241, -0.11710157254360681},
    {1064.1347732238048, 1522.8608285790369, 0.36732474209111715, 0.40254259237312984},
    {370.4262029327702, 576.35069515910163, -0.1328050360992189, -0.28099336594667645},
    {543.76760170532896, 1196.0279250518336, -0.0074762286135313556, 0.16807064647562489},
    {708.87312997819299, 497.28154359023489, 0.1117785583744767, -0.33772023766239206},
    {437.20978783645251, 1280.4734153725994, -0.084729793467622522, 0.22913135278884106},
    {474.22191401583865, 1500.1504473258574, -0.057706867737721032, 0.3872635488358826},
    {738.71460423496751, 1413.6782910623429, 0.13351568492513577, 0.32499406031682304},
    {0, 0, -0.40092246754239425, -0.69783312987359469},
    {1079, 1919, 0.38020179063821063, 0.69242900588195377},
};

constexpr ProjectCase kStrongProjected[] = {
    {6.5660750650415149, -2.7482753022087949, 10.043745821488937, 1098.0942752952706,
     163.27867312681735},
    {1.0878289020681189, 3.8319489964134115, 13.157817612873071, 703.74915743436918,
     592.83247183316155},
    {-0.24761453802509356, 0.41534333456892658, 3.3007462732067641, 579.58990163538044,
     462.3513285759484},
    {6.5346107029104488, 0.34484706300974943, 13.403340995709952, 1004.5744684424645,
     379.7638708107151},
    {-0.74137432350577204, 0.30070586004210398, 1.2730988700688599, 217.38777684588092,
     535.4364972998651},
    {2.1929025890237024, 0.012687017985011633, 8.3465755216250184, 845.31359847414274,
     361.00698667033049},
    {3.3934309823626845, 2.9406964872800665, 8.2449673253172797, 943.46212031997902,
     630.48964394951781},
    {0.15832508607707263, 1.6086638534288402, 5.5301147842757832, 661.60705118765372,
     592.97661392355326},
    {-5.3112842119268704, 2.234673416065081, 9.4575489923659752, 230.14755449169434,
     536.45367082338885},
    {-4.4519955772931441, 3.0341491556402191, 10.209422596305414, 314.35967165533117,
     586.84732015871145},
    {-2.1703486924092243, -0.57685140686890812, 5.7294020584340535, 348.3270841403866,
     280.6587814004385},
    {-3.0844513945098488, -2.0561434140899473, 8.0251216504433174, 348.7141819079996,
     161.55063956925002},
};

constexpr UndistortCase kStrongUndistorted[] = {
    {509.68890019274721, 605.131714604026, -0.1671960842450107, 0.30897205601172656},
    {1006.2284226250373, 460.72158415933137, 0.49226765099058517, 0.13171644501574131},
    {634.4058150084627, 340.12712592089872, -0.0061183911651024559, -0.023875689759773777},
    {606.54616899662858, 678.43201201910142, -0.042567154933606376, 0.40584482158212498},
    {943.64527732953752, 29.890987055503754, 0.42107189253606181, -0.44526855271926408},
    {969.20107569623508, 369.13532235259436, 0.43469362601771355, 0.011823702877277241},
    {228.20654020368499, 281.84911883416697, -0.55831826792602679, -0.10375648817002416},
    {1201.7391432277745, 153.08845437362422, 0.8595877643004024, -0.30915722973976828},
    {1040.2059275232032, 290.2233250744145, 0.54449021507780648, -0.092487827885958815},
    {750.41605714140258, 133.73320062089732, 0.14310627189321434, -0.28383271706652391},
    {1038.9604971015131, 417.62928767518133, 0.54171214024033276, 0.076062651436319476},
    {571.62672724855679, 573.82053272478481, -0.086257709187533671, 0.26644216224681105},
    {0, 0, -1.0743414200186399, -0.59411532143578027},
    {1279, 719, 1.0845172842683053, 0.58983354445057523},
};

void ExpectMatchesOpenCv(const PinholeCamera& camera, const ProjectCase* projected,
                         std::size_t num_projected, const UndistortCase* undistorted,
                         std::size_t num_undistorted) {
  for (std::size_t i = 0; i < num_projected; ++i) {
    const ProjectCase& c = projected[i];
    const Eigen::Vector2d pixel = camera.Project({c.x, c.y, c.z});
    EXPECT_NEAR(pixel.x(), c.u, 1e-6) << "point " << i;
    EXPECT_NEAR(pixel.y(), c.v, 1e-6) << "point " << i;
  }
  for (std::size_t i = 0; i < num_undistorted; ++i) {
    const UndistortCase& c = undistorted[i];
    const Eigen::Vector2d normalized = camera.Unproject({c.u, c.v});
    // Compared in pixels: the error in normalised coordinates times f.
    EXPECT_NEAR(normalized.x() * camera.fx, c.x * camera.fx, 1e-6) << "pixel " << i;
    EXPECT_NEAR(normalized.y() * camera.fy, c.y * camera.fy, 1e-6) << "pixel " << i;
  }
}

TEST(CameraTest, MatchesOpenCvForFox) {
  ExpectMatchesOpenCv(FoxCamera(), kFoxProjected, std::size(kFoxProjected), kFoxUndistorted,
                      std::size(kFoxUndistorted));
}

TEST(CameraTest, MatchesOpenCvForStrongDistortion) {
  ExpectMatchesOpenCv(StrongCamera(), kStrongProjected, std::size(kStrongProjected),
                      kStrongUndistorted, std::size(kStrongUndistorted));
}

TEST(CameraTest, KIsTheIntrinsicMatrix) {
  const PinholeCamera camera = FoxCamera();
  const Eigen::Matrix3d k = camera.K();
  const Eigen::Vector3d p(0.3, -0.2, 2);
  const Eigen::Vector3d h = k * p;
  EXPECT_LT((h.head<2>() / h.z() - camera.WithoutDistortion().Project(p)).norm(), 1e-12);
  EXPECT_EQ(k(2, 2), 1);
  EXPECT_EQ(k(0, 1), 0);
}

// Unproject must invert Project to 1e-10 everywhere in the image, corners
// included, for both the fox and a strongly distorted camera.
TEST(CameraTest, UnprojectInvertsProjectOverTheWholeImage) {
  for (const PinholeCamera& camera : {FoxCamera(), StrongCamera()}) {
    double worst = 0;
    for (double v = -0.5; v <= camera.height - 0.5; v += camera.height / 40.0) {
      for (double u = -0.5; u <= camera.width - 0.5; u += camera.width / 40.0) {
        const Eigen::Vector2d n = camera.Unproject({u, v});
        const Eigen::Vector2d pixel = camera.Project({n.x(), n.y(), 1});
        worst = std::max(worst, (pixel - Eigen::Vector2d(u, v)).norm());
        EXPECT_LT((camera.Distort(n) -
                   Eigen::Vector2d((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy))
                      .norm(),
                  1e-10);
      }
    }
    EXPECT_LT(worst, 1e-8) << "pixels";
  }
}

TEST(CameraTest, UndistortInvertsDistort) {
  const PinholeCamera camera = StrongCamera();
  for (double y = -0.5; y <= 0.5; y += 0.05) {
    for (double x = -0.8; x <= 0.8; x += 0.05) {
      const Eigen::Vector2d n(x, y);
      EXPECT_LT((camera.Undistort(camera.Distort(n)) - n).norm(), 1e-10) << n.transpose();
    }
  }
}

TEST(CameraTest, NoDistortionIsPinhole) {
  const PinholeCamera camera = FoxCamera().WithoutDistortion();
  EXPECT_TRUE(camera.distortion.IsZero());
  EXPECT_EQ(camera.fx, FoxCamera().fx);
  const Eigen::Vector2d pixel = camera.Project({0.5, -1, 4});
  EXPECT_NEAR(pixel.x(), camera.fx * 0.125 + camera.cx, 1e-12);
  EXPECT_NEAR(pixel.y(), -camera.fy * 0.25 + camera.cy, 1e-12);
  EXPECT_LT((camera.Unproject(pixel) - Eigen::Vector2d(0.125, -0.25)).norm(), 1e-15);
}

TEST(CameraTest, ProjectBehindCameraThrows) {
  EXPECT_THROW(FoxCamera().Project({0, 0, 0}), std::invalid_argument);
  EXPECT_THROW(FoxCamera().Project({0, 0, -1}), std::invalid_argument);
}

// Scaling keeps pixel edges in place: the image spans [-0.5, W - 0.5], so a
// point seen at u is seen at (u + 0.5) * s - 0.5 after scaling.
TEST(CameraTest, ScaledKeepsFieldOfViewAndPixelEdges) {
  const PinholeCamera camera = FoxCamera();
  const PinholeCamera half = camera.Scaled(540);
  EXPECT_EQ(half.width, 540);
  EXPECT_EQ(half.height, 960);
  EXPECT_DOUBLE_EQ(half.fx, camera.fx / 2);
  EXPECT_DOUBLE_EQ(half.cx, (camera.cx + 0.5) / 2 - 0.5);
  EXPECT_DOUBLE_EQ(half.cy, (camera.cy + 0.5) / 2 - 0.5);
  const Eigen::Vector3d p(0.4, -0.7, 3);
  const Eigen::Vector2d full_pixel = camera.Project(p);
  const Eigen::Vector2d half_pixel = half.Project(p);
  EXPECT_NEAR(half_pixel.x(), (full_pixel.x() + 0.5) * 0.5 - 0.5, 1e-9);
  EXPECT_NEAR(half_pixel.y(), (full_pixel.y() + 0.5) * 0.5 - 0.5, 1e-9);
  // The image corner stays the image corner.
  PinholeCamera pinhole = camera.WithoutDistortion();
  const Eigen::Vector2d corner = pinhole.Unproject({-0.5, -0.5});
  EXPECT_LT((pinhole.Scaled(270).Unproject({-0.5, -0.5}) - corner).norm(), 1e-12);
}

// A height that does not scale to an integer is rounded, and y gets its own
// exact factor so that the vertical field of view is kept too.
TEST(CameraTest, ScaledRoundsHeight) {
  PinholeCamera camera;
  camera.width = 1000;
  camera.height = 667;
  camera.fx = camera.fy = 800;
  camera.cx = 499.5;
  camera.cy = 333;
  const PinholeCamera scaled = camera.Scaled(500);
  EXPECT_EQ(scaled.height, 334);  // 333.5 rounds up
  const double sy = 334.0 / 667;
  EXPECT_DOUBLE_EQ(scaled.fx, 400);
  EXPECT_DOUBLE_EQ(scaled.fy, 800 * sy);
  EXPECT_DOUBLE_EQ(scaled.cy, (333 + 0.5) * sy - 0.5);
  EXPECT_THROW(camera.Scaled(0), std::invalid_argument);
  EXPECT_THROW(PinholeCamera().Scaled(10), std::invalid_argument);
}

TEST(CameraTest, ValidateNamesFieldAndValue) {
  EXPECT_EQ(FoxCamera().Validate(), "");
  PinholeCamera camera = FoxCamera();
  camera.width = 0;
  EXPECT_EQ(camera.Validate(), "width is 0 (must be positive)");
  camera = FoxCamera();
  camera.height = -3;
  EXPECT_EQ(camera.Validate(), "height is -3 (must be positive)");
  camera = FoxCamera();
  camera.fx = -2.5;
  EXPECT_EQ(camera.Validate(), "fx is -2.5 (must be positive and finite)");
  camera = FoxCamera();
  camera.fy = std::numeric_limits<double>::infinity();
  EXPECT_EQ(camera.Validate(), "fy is inf (must be positive and finite)");
  camera = FoxCamera();
  camera.cy = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(camera.Validate(), "cy is nan (must be finite)");
  camera = FoxCamera();
  camera.distortion.p2 = std::numeric_limits<double>::infinity();
  EXPECT_EQ(camera.Validate(), "p2 is inf (must be finite)");
}

}  // namespace
}  // namespace ugs
