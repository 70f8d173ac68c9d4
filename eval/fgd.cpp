// The official GENEA 2023 FGD pipeline on joint positions (see fgd.h), and its input facts: the
// 56 joints and the per-dimension normalisation mean/std of the challenge's feature extractor
// (from genea_challenge_2023 evaluation_metric/train_AE.py, as listed in fgd_input.json).
#include "eval/fgd.h"

#include <algorithm>
#include <sstream>

#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/util/error.h"
#include "eval/frechet.h"

namespace llanim::eval {

const std::vector<FgdJoint>& genea2023_fgd_joints() {
  // {name, {mean x, y, z}, {std x, y, z}}, world positions in cm.
  static const std::vector<FgdJoint> joints = {
    {"body_world",
     {0.06847747184608119, 0.0357063580846738, 0.058578770784627525},
     {8.255541100752382, 0.6939720601761805, 5.222482738827612}},
    {"b_root",
     {0.06847747184608119, 183.03570635799917, 0.058578770784627525},
     {8.255541100752382, 0.693972060176339, 5.222482738827612}},
    {"b_l_upleg",
     {16.923291745240235, 168.35926808117108, 0.041955713046869694},
     {9.42100963255725, 2.188372644619285, 6.361481612445378}},
    {"b_l_leg",
     {22.215592763704525, 96.00786795875209, 7.367188758228035},
     {6.176403474432683, 2.03443820178515, 11.830267060993494}},
    {"b_r_upleg",
     {-17.300431170968334, 168.94294163004272, -0.24727338642555735},
     {9.348297312453099, 1.9986317079084224, 6.001779897668299}},
    {"b_r_leg",
     {-20.8715950848037, 96.38631298614739, 5.896949875381165},
     {8.162462099200143, 2.2708856073173265, 12.143746363244206}},
    {"b_spine0",
     {0.20216133904775593, 186.95854383542118, -6.432579379678317},
     {8.07002281773558, 1.146760813248187, 5.218745502524028}},
    {"b_spine1",
     {0.6098873474970944, 208.91504190095858, -4.915889192590782},
     {7.302334393532628, 1.0869661835365756, 5.640455884072193}},
    {"b_spine2",
     {1.0909151123302776, 229.8609722171563, -12.6793862809497},
     {7.477263866275783, 1.2241260130341458, 5.704034599390462}},
    {"b_spine3",
     {1.928591364103774, 266.5012367723191, -15.976334397752815},
     {8.93140892031836, 1.3043997705897612, 6.246232138662631}},
    {"b_l_shoulder",
     {7.714763567890464, 280.55824733756486, 1.9359663647433214},
     {9.656330236153833, 1.7514046003701789, 6.8102931179285715}},
    {"b_l_arm",
     {39.544279960636416, 270.51838703291963, -9.270711837971861},
     {9.369187221685337, 3.7379417578069427, 9.746046092317828}},
    {"b_l_arm_twist",
     {39.544279960636416, 270.51838703291963, -9.270711837971861},
     {9.369187221685337, 3.7379417578069427, 9.746046092317828}},
    {"b_l_forearm",
     {50.81093482089116, 222.26787089133526, -4.277154500217943},
     {10.227838670518729, 7.286263937298487, 13.107272130744121}},
    {"b_l_wrist_twist",
     {50.17939487042671, 194.5012435696503, 21.649902584660502},
     {17.056602336480278, 28.775355928036703, 17.65156414660871}},
    {"b_l_wrist",
     {47.55546776177503, 193.07937915800173, 24.449814516984887},
     {17.616759573364362, 31.57948329721122, 17.58583620094351}},
    {"b_l_pinky1",
     {51.68258742769814, 183.1130622846742, 28.598284340608124},
     {22.409700875985976, 36.64470600046972, 22.894290518164947}},
    {"b_l_pinky2",
     {52.31257982349485, 178.7300103572332, 29.752167196655417},
     {24.53008313723881, 39.07577209642486, 25.295457925596633}},
    {"b_l_pinky3",
     {52.11476016985293, 176.2234409034844, 29.338322795250296},
     {25.690655337228268, 40.177065667200765, 26.808543783812727}},
    {"b_l_ring1",
     {49.57245060363262, 183.6685185194845, 30.764422876178404},
     {22.2591494319307, 38.401747944200125, 21.950631662738534}},
    {"b_l_ring2",
     {49.51180617225469, 177.9781510143326, 31.345989263749335},
     {24.854161656529712, 41.50067854859389, 25.042011259666936}},
    {"b_l_ring3",
     {48.984835786867286, 174.72433725238744, 30.80040989078595},
     {26.473295311534336, 43.197994006554005, 27.221170133903826}},
    {"b_l_middle1",
     {46.938570200832714, 184.18559365577823, 32.38094931234402},
     {22.10861269363438, 40.10343062678119, 21.14882281947506}},
    {"b_l_middle2",
     {46.63205116111747, 177.99271292951627, 33.3617908178335},
     {25.013596742327397, 43.87399009904381, 24.52999507148788}},
    {"b_l_middle3",
     {45.70316718692669, 175.00854125031574, 32.71919596837255},
     {26.52013512923851, 45.59851255330215, 26.774862236150504}},
    {"b_l_index1",
     {43.53471060814086, 184.72586361214883, 32.65900465541941},
     {21.725195479879996, 41.3712584397316, 20.536614369930735}},
    {"b_l_index2",
     {43.144235682959376, 179.3784708387911, 34.567474274114595},
     {24.39943341761268, 45.32943762847826, 23.38680984964916}},
    {"b_l_index3",
     {42.55463405258724, 176.60663073315192, 34.61292128747094},
     {25.786178720369854, 47.14171501427746, 25.319483052572473}},
    {"b_l_thumb0",
     {46.18735692733591, 192.1666386454192, 25.212175451995105},
     {17.914690428682025, 32.89781536653379, 17.7403567588838}},
    {"b_l_thumb1",
     {42.415178023338235, 190.40999141207104, 24.34708837726526},
     {18.181332875330988, 34.64247649156103, 18.418610850063928}},
    {"b_l_thumb2",
     {38.476911084063474, 186.96434952919546, 26.5919414956809},
     {19.771894506185426, 39.40693746620956, 19.868089428475518}},
    {"b_l_thumb3",
     {36.13208594764687, 183.66904789495973, 28.92036860488664},
     {21.55081438729135, 43.62997102172089, 21.5116223452909}},
    {"b_r_shoulder",
     {-3.260172112764866, 280.83999461595937, 1.9124809183428453},
     {9.702982004349828, 1.7826399048001014, 6.831726011211061}},
    {"b_r_arm",
     {-35.07458946647343, 272.1779993206412, -10.188934519524462},
     {9.990627742798965, 4.4897264818483995, 9.924705741596368}},
    {"b_r_arm_twist",
     {-35.07458946647343, 272.1779993206412, -10.188934519524462},
     {9.990627742798965, 4.4897264818483995, 9.924705741596368}},
    {"b_r_forearm",
     {-44.221430642610315, 224.12986592661338, -2.1810619636426996},
     {11.786532337428321, 9.522123886195812, 12.65776670636571}},
    {"b_r_wrist_twist",
     {-48.22807185664309, 197.1836151601496, 21.820415520252148},
     {17.031859201169226, 33.584280601824254, 18.38674479122489}},
    {"b_r_wrist",
     {-46.33444054575024, 195.86804954902195, 25.039544449623758},
     {17.777049225781234, 36.38401573078446, 18.127686404978764}},
    {"b_r_thumb0",
     {-45.13668197604728, 194.955477133584, 26.116667176956216},
     {18.17511401763394, 37.691189634409334, 18.084351816160314}},
    {"b_r_thumb1",
     {-41.092202689799706, 193.1729063777209, 26.266446799572222},
     {18.551140073870705, 39.31562974080336, 18.02247544203335}},
    {"b_r_thumb2",
     {-37.40708496857298, 189.6782655958083, 29.307581254228797},
     {20.28661077866561, 43.99125147305048, 18.701801984691905}},
    {"b_r_thumb3",
     {-35.636081168567486, 186.31843980348182, 31.96766893075243},
     {22.30030442409078, 48.11743158915539, 19.99370126076239}},
    {"b_r_pinky1",
     {-50.79671007842462, 186.06135889526658, 28.08238050295619},
     {21.89724529987023, 42.49461135019713, 23.793704882062592}},
    {"b_r_pinky2",
     {-51.43370660186226, 181.74414430313067, 29.05281490814699},
     {23.74127743788964, 45.32675754902733, 26.24880800837308}},
    {"b_r_pinky3",
     {-50.935496917944754, 179.24853570625916, 28.80991130269415},
     {24.594991051498763, 46.72175188102939, 27.67702463406083}},
    {"b_r_middle1",
     {-47.240733921717286, 187.10254399331873, 32.83320587793653},
     {22.183607917647112, 45.59612353311565, 21.613578453862164}},
    {"b_r_middle2",
     {-46.90782281703879, 180.84945866262322, 34.0909044604069},
     {24.6049569241885, 50.12226277439626, 24.67927794755758}},
    {"b_r_middle3",
     {-45.500171172703396, 177.78021908057028, 33.90137244712666},
     {25.732481639988514, 52.301113166777355, 26.560623330610035}},
    {"b_r_ring1",
     {-49.34991372818972, 186.60529710991787, 30.652207359792364},
     {22.023636510505785, 44.0923860001992, 22.687839346541782}},
    {"b_r_ring2",
     {-49.09096325437287, 180.95734931633348, 31.311876315818232},
     {24.11276937550739, 47.8236277337321, 25.586912334755322}},
    {"b_r_ring3",
     {-48.05107944797273, 177.7834688982274, 31.007569225066618},
     {25.285414927567018, 49.8865610793381, 27.509628579848478}},
    {"b_r_index1",
     {-44.02123442944895, 187.60657246793522, 33.93921950361445},
     {22.140064803278623, 46.596465179326735, 20.51837959275402}},
    {"b_r_index2",
     {-43.76597286425863, 182.3069165226035, 36.05010015011614},
     {24.421617248855064, 51.09661706141259, 22.99069540500737}},
    {"b_r_index3",
     {-42.954543530752, 179.48150399466223, 36.4037713410187},
     {25.553481257475042, 53.30714083193669, 24.588120394659704}},
    {"b_neck0",
     {2.5187557703509666, 291.83247385777486, -9.389368690830807},
     {10.509501956123042, 1.3845656231709993, 7.232725520260621}},
    {"b_head",
     {2.4539357753355553, 304.03709615227046, -2.881607696619349},
     {10.735209001060486, 1.9048225062899646, 7.924571615243941}},
  };
  return joints;
}

namespace {

torch::Tensor joint_table(bool mean) {
  const auto& joints = genea2023_fgd_joints();
  auto t = torch::empty({int64_t(joints.size()) * 3}, torch::kFloat64);
  auto* p = t.data_ptr<double>();
  for (size_t j = 0; j < joints.size(); ++j)
    for (int k = 0; k < 3; ++k) p[3 * j + k] = mean ? joints[j].mean[k] : joints[j].std[k];
  return t;
}

}  // namespace

torch::Tensor genea2023_fgd_mean() { return joint_table(true); }
torch::Tensor genea2023_fgd_std() { return joint_table(false); }

torch::Tensor select_fgd_joints(const torch::Tensor& world, const motion::Skeleton& skeleton) {
  if (world.dim() != 3 || world.size(1) != skeleton.num_joints() || world.size(2) != 3) {
    std::ostringstream os;
    os << "FGD: world positions must be (F, " << skeleton.num_joints() << ", 3), got "
       << world.sizes();
    throw Error(os.str());
  }
  std::vector<int64_t> index;
  for (const auto& j : genea2023_fgd_joints()) index.push_back(skeleton.require(j.name));
  const auto idx = torch::tensor(index, torch::kLong);
  return world.index_select(1, idx).reshape({world.size(0), -1});
}

torch::Tensor fgd_chunks(const torch::Tensor& positions, int64_t frames, int64_t stride) {
  const int64_t dims = int64_t(genea2023_fgd_joints().size()) * 3;
  if (positions.dim() < 2 || positions.numel() != positions.size(0) * dims) {
    std::ostringstream os;
    os << "FGD: positions must be (F, " << dims << ") or (F, " << dims / 3 << ", 3), got "
       << positions.sizes();
    throw Error(os.str());
  }
  const int64_t n = positions.size(0);
  const auto x = (positions.to(torch::kFloat64).reshape({n, dims}) - genea2023_fgd_mean()) /
                 genea2023_fgd_std();
  std::vector<torch::Tensor> chunks;
  for (int64_t i = 0; i < n - frames; i += stride) chunks.push_back(x.slice(0, i, i + frames));
  if (chunks.empty()) return torch::empty({0, frames, dims}, torch::kFloat64);
  return torch::stack(chunks);
}

torch::Tensor fgd_positions_from_bvh(const std::filesystem::path& bvh) {
  const auto motion = motion::read_bvh(bvh);
  try {
    return select_fgd_joints(motion::world_positions(motion), motion.skeleton);
  } catch (const Error& e) {
    fail(bvh, e.what());
  }
}

std::vector<std::filesystem::path> bvh_files_in(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) fail(dir, "not a directory");
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ".bvh") files.push_back(e.path());
  if (files.empty()) fail(dir, "no .bvh files");
  std::sort(files.begin(), files.end());
  return files;
}

FgdEvaluator::FgdEvaluator(const std::filesystem::path& checkpoint)
    : model_(load_fgd_autoencoder(checkpoint)) {
  const int64_t dims = int64_t(genea2023_fgd_joints().size()) * 3;
  if (model_->pose_dim != dims)
    fail(checkpoint, "pose_dim " + std::to_string(model_->pose_dim) + ", the GENEA 2023 FGD input has " +
                         std::to_string(dims));
}

torch::Tensor FgdEvaluator::latents(const torch::Tensor& chunks) const {
  torch::NoGradGuard no_grad;
  const auto x = chunks.to(torch::kFloat32);
  std::vector<torch::Tensor> out;
  // Eval-mode BatchNorm makes every chunk independent: batching only bounds memory.
  constexpr int64_t kBatch = 1024;
  for (int64_t i = 0; i < x.size(0); i += kBatch)
    out.push_back(model_->encode(x.slice(0, i, std::min(i + kBatch, x.size(0)))));
  if (out.empty()) return torch::empty({0, 32}, torch::kFloat64);
  return torch::cat(out).to(torch::kFloat64);
}

torch::Tensor FgdEvaluator::chunks_of(const std::vector<torch::Tensor>& clips) const {
  std::vector<torch::Tensor> all;
  for (const auto& c : clips) all.push_back(fgd_chunks(c, n_frames()));
  if (all.empty()) return torch::empty({0, n_frames(), model_->pose_dim}, torch::kFloat64);
  return torch::cat(all);
}

FgdResult FgdEvaluator::compare_chunks(const torch::Tensor& real, const torch::Tensor& generated) const {
  for (const auto* t : {&real, &generated}) {
    if (t->size(0) < 2)
      throw Error(std::string("FGD: the ") + (t == &real ? "real" : "generated") + " set has " +
                  std::to_string(t->size(0)) + " chunks of " + std::to_string(n_frames()) +
                  " frames; at least 2 are needed");
  }
  FgdResult r;
  r.chunks_real = real.size(0);
  r.chunks_generated = generated.size(0);
  r.fgd = frechet_distance(latents(generated), latents(real));
  // The official raw-space samples are the float32 encoder inputs, flattened.
  const auto flat = [](const torch::Tensor& c) {
    return c.to(torch::kFloat32).reshape({c.size(0), -1}).to(torch::kFloat64);
  };
  r.fgd_raw_space = frechet_distance(flat(generated), flat(real));
  return r;
}

FgdResult FgdEvaluator::compare_bvh(const std::vector<std::filesystem::path>& real,
                                    const std::vector<std::filesystem::path>& generated) const {
  std::vector<torch::Tensor> r, g;
  for (const auto& f : real) r.push_back(fgd_positions_from_bvh(f));
  for (const auto& f : generated) g.push_back(fgd_positions_from_bvh(f));
  return compare_positions(r, g);
}

FgdResult FgdEvaluator::compare_bvh_dirs(const std::filesystem::path& real_dir,
                                         const std::filesystem::path& generated_dir) const {
  return compare_bvh(bvh_files_in(real_dir), bvh_files_in(generated_dir));
}

FgdResult FgdEvaluator::compare_positions(const std::vector<torch::Tensor>& real,
                                          const std::vector<torch::Tensor>& generated) const {
  return compare_chunks(chunks_of(real), chunks_of(generated));
}

}  // namespace llanim::eval
