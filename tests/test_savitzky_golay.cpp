// Savitzky-Golay smoothing (core/motion/savitzky_golay.h) against scipy.signal.savgol_filter.
#include "core/motion/savitzky_golay.h"
#include "core/util/error.h"
#include "tests/test_util.h"

namespace llanim::motion {
namespace {

// Reference values from Debian's python3 (scipy 1.10.1, numpy), mode='interp' (the default):
//   import numpy as np
//   from scipy.signal import savgol_filter
//   t = np.arange(25, dtype=np.float64)
//   x = np.stack([np.sin(0.3 * t) + 0.01 * t * t, np.cos(0.7 * t) * (1 + 0.1 * t)], axis=1)
//   for w, o in [(9, 2), (5, 3), (7, 0)]:
//       print(repr(savgol_filter(x, w, o, axis=0)))   # printed with %.17g
// savgol_filter(x, 9, 2, axis=0)
const double kSg_9_2[25][2] = {
    -0.03176875957901585, 1.5626637899430598,
    0.32793651032935545, 0.44728228905240286,
    0.6336188392834784, -0.36234179575005254,
    0.8852782272833527, -0.86620846446430622,
    1.0829146743289777, -1.0643177170903582,
    1.2377297793269157, -1.0599973771987268,
    1.3243139248449931, -0.52186761420189043,
    1.3447587794257823, 0.34935361218249567,
    1.3088505779268371, 1.1550675421536489,
    1.2331959463067319, 1.4810177293516831,
    1.139738481186886, 1.1087312672013536,
    1.0537985937189167, 0.14892209800215966,
    1.0018117126670087, -0.98030141163815931,
    1.0089668862877588, -1.7344155618182588,
    1.0969567196687269, -1.7048967155757548,
    1.2820396389219915, -0.83668377108320136,
    1.5735875744012355, 0.51350017130584347,
    1.9732487940752148, 1.7206467909447656,
    2.4748006686590647, 2.1807085547191867,
    3.0647055205557638, 1.611767749365195,
    3.7233199042772718, 0.21745290852715621,
    4.3845522927828089, -0.49354974221283654,
    5.0879759790957895, -1.3133450264952662,
    5.8335909632162188, -2.2419329443201335,
    6.621397245144097, -3.279313495687437};

// savgol_filter(x, 5, 3, axis=0)
const double kSg_5_3[25][2] = {
    -6.4363731173934353e-05, 0.99764933897409813,
    0.30577766158603359, 0.85072905011654387,
    0.60425629100799405, 0.18985660532487886,
    0.87279115989194767, -0.65282375721020147,
    1.0914016258114745, -1.2975811737974761,
    1.2468127584452831, -1.3744086255715968,
    1.3331815761259809, -0.76049097967508095,
    1.352618981990553, 0.32126524422329944,
    1.3150012032899376, 1.3761081012729017,
    1.2370875774225842, 1.8635383605814666,
    1.1410234902381662, 1.4723921215366627,
    1.0523621946741537, 0.30571329536085279,
    0.99778221477491447, -1.1296524264666874,
    1.0027042325941771, -2.141746860556927,
    1.0890203343763494, -2.1868785366053869,
    1.2731384556924379, -1.1571638476954091,
    1.5645167094224419, 0.52797723933784069,
    1.9648185207004227, 2.0885711306942984,
    2.4677640381013726, 2.7450103478070988,
    3.0596910940660376, 2.1061783296898033,
    3.7207756056396173, 0.39214364689944481,
    4.4268024007610194, -1.6315357830865751,
    5.1513282874642083, -2.9947814318556656,
    5.8685818150876434, -3.0860835083635365,
    6.55363235117429, -1.5571958801680887};

// savgol_filter(x, 7, 0, axis=0)
const double kSg_7_0[25][2] = {
    0.77955304187619057, -0.30274665435771758,
    0.77955304187619057, -0.30274665435771758,
    0.77955304187619057, -0.30274665435771758,
    0.77955304187619068, -0.30274665435771764,
    0.97286866568317265, -0.40030793606937798,
    1.117146233381717, -0.32106619674001913,
    1.207537291501545, -0.078813219933133477,
    1.2457934484204567, 0.2303445578763556,
    1.2401099084046749, 0.46480118462144671,
    1.2043934184191167, 0.50226546917565951,
    1.1570200198388065, 0.30293084478188281,
    1.1191935714013121, -0.061368309656658154,
    1.1130516716561338, -0.43063415270071964,
    1.1596881732176096, -0.62662254744353929,
    1.2772689317336667, -0.53882464874436864,
    1.4794091041032753, -0.18506297315532644,
    1.7739569470600203, 0.28585240397286649,
    2.1622927557721696, 0.6558483096193034,
    2.6392055661861611, 0.73854994599432411,
    3.1933586349259433, 0.47274894398732481,
    3.8083021168150912, -0.038315468322686938,
    4.463942480554647, -0.5652721821483222,
    4.4639424805546453, -0.56527218214832209,
    4.4639424805546453, -0.56527218214832209,
    4.4639424805546453, -0.56527218214832209};


torch::Tensor input() {
  const auto t = torch::arange(25, torch::kFloat64);
  return torch::stack({torch::sin(0.3 * t) + 0.01 * t * t, torch::cos(0.7 * t) * (1 + 0.1 * t)}, 1);
}

torch::Tensor table(const double (&v)[25][2]) {
  return torch::from_blob(const_cast<double*>(&v[0][0]), {25, 2}, torch::kFloat64).clone();
}

TEST(SavitzkyGolay, MatchesScipyInterpMode) {
  const auto x = input();
  EXPECT_TENSOR_NEAR(SavitzkyGolay(9, 2)(x), table(kSg_9_2), 1e-9);
  EXPECT_TENSOR_NEAR(SavitzkyGolay(5, 3)(x), table(kSg_5_3), 1e-9);
  EXPECT_TENSOR_NEAR(SavitzkyGolay(7, 0)(x), table(kSg_7_0), 1e-9);
}

TEST(SavitzkyGolay, KeepsDtypeAndShape) {
  const auto x = input().to(torch::kFloat32);
  const auto y = SavitzkyGolay(9, 2)(x);
  EXPECT_EQ(y.scalar_type(), torch::kFloat32);
  EXPECT_TENSOR_NEAR(y, table(kSg_9_2), 1e-5);
  // A 1-D sequence is smoothed along its only axis.
  EXPECT_TENSOR_NEAR(SavitzkyGolay(9, 2)(input().select(1, 0).contiguous()),
                     table(kSg_9_2).select(1, 0), 1e-9);
}

TEST(SavitzkyGolay, PreservesPolynomialsUpToOrder) {
  // A least-squares polynomial fit reproduces any polynomial of at most its order exactly,
  // edges included.
  const auto t = torch::arange(40, torch::kFloat64);
  const auto cubic = (0.5 - 0.2 * t + 0.03 * t * t - 0.001 * t * t * t).unsqueeze(1);
  EXPECT_TENSOR_NEAR(SavitzkyGolay(11, 3)(cubic), cubic, 1e-9);
}

TEST(SavitzkyGolay, ShortSequenceFitsWholePolynomial) {
  // 4 frames with window 9: one polynomial of order min(2, 3) = 2 through all of them; a
  // quadratic is reproduced, and 1 frame is returned unchanged.
  const auto t = torch::arange(4, torch::kFloat64);
  const auto q = (1.0 + 2.0 * t - 0.5 * t * t).unsqueeze(1);
  EXPECT_TENSOR_NEAR(SavitzkyGolay(9, 2)(q), q, 1e-12);
  const auto one = torch::tensor({{3.5, -1.0}}, torch::kFloat64);
  EXPECT_TENSOR_NEAR(SavitzkyGolay(9, 2)(one), one, 1e-12);
  EXPECT_EQ(SavitzkyGolay(9, 2)(torch::zeros({0, 3})).sizes(), (std::vector<int64_t>{0, 3}));
  // Exactly window frames: the whole-window polynomial everywhere (= least-squares fit).
  const auto x = input().narrow(0, 0, 9);
  const auto y = SavitzkyGolay(9, 2)(x);
  EXPECT_GT(testing::max_abs_diff(y, x), 1e-3);
  EXPECT_TENSOR_NEAR(SavitzkyGolay(9, 8)(x), x, 1e-9);  // order 8 through 9 points interpolates
}

TEST(SavitzkyGolay, RejectsBadParameters) {
  EXPECT_THROW(SavitzkyGolay(8, 2), Error);
  EXPECT_THROW(SavitzkyGolay(5, 5), Error);
  EXPECT_THROW(SavitzkyGolay(5, -1), Error);
  EXPECT_THROW(SavitzkyGolay(9, 2)(torch::zeros({10, 2}, torch::kInt64)), Error);
}

}  // namespace
}  // namespace llanim::motion
