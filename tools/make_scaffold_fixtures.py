#!/usr/bin/python3
"""Regenerates every file under tests/fixtures/scaffold_gs/: small Scaffold-GS checkpoint folders
written exactly the way the reference implementation (city-super/Scaffold-GS @ 59c833b) saves them,
plus the values the C++ reader and decoder tests compare against, computed here with torch.

Needs Debian's python3-torch (torch 1.13, CPU) and python3-numpy; nothing else (no plyfile, no
einops: the PLY is written byte for byte as plyfile writes it, and einops' repeat is the
repeat_interleave it expands to). Run from anywhere:

    /usr/bin/python3 tools/make_scaffold_fixtures.py

Deterministic (torch.manual_seed / numpy RandomState): running it twice gives identical files. (The
.pt files' TorchScript debug tables hold the tracing frames' file names and line numbers: the script
runs its code under the relative name tools/make_scaffold_fixtures.py, so the checkout's location
does not matter, but editing the script changes those bytes, never the values.)

Layout, per case (default, full, unite):
    <case>/cfg_args                                   str(Namespace(**vars(lp.extract(args))))
    <case>/point_cloud/iteration_<N>/point_cloud.ply  GaussianModel.save_ply
    <case>/point_cloud/iteration_<N>/*.pt             save_mlp_checkpoints(mode='split')
                                   or checkpoints.pth save_mlp_checkpoints(mode='unite')
    <case>/expected/reference_values.json             a few stored values, per iteration
    <case>/expected/views.json                        [{"camera", "appearance_index"}]
    <case>/expected/view_<c>.camera.json              CAMERA.json (docs/conventions.md)
    <case>/expected/view_<c>.visible.txt              anchors the prefilter passes
    <case>/expected/view_<c>.csv                      the kept neural Gaussians
The expected views are for the highest iteration (what the reader loads by default).

The only difference from a checkpoint written by a CUDA training run: the tensors were on the
CPU, so the storages' location string in data.pkl is 'cpu' instead of 'cuda:0'.
"""

import json
import math
import os
import shutil
import sys
import types
from argparse import ArgumentParser, Namespace

import numpy as np
import torch
from torch import nn

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures", "scaffold_gs")


# --- arguments/__init__.py (reference), copied: cfg_args is the repr of lp.extract(args) -------------

class GroupParams:
    pass


class ParamGroup:
    def __init__(self, parser: ArgumentParser, name: str, fill_none=False):
        group = parser.add_argument_group(name)
        for key, value in vars(self).items():
            shorthand = False
            if key.startswith("_"):
                shorthand = True
                key = key[1:]
            t = type(value)
            value = value if not fill_none else None
            if shorthand:
                if t == bool:
                    group.add_argument("--" + key, ("-" + key[0:1]), default=value, action="store_true")
                else:
                    group.add_argument("--" + key, ("-" + key[0:1]), default=value, type=t)
            else:
                if t == bool:
                    group.add_argument("--" + key, default=value, action="store_true")
                else:
                    group.add_argument("--" + key, default=value, type=t)

    def extract(self, args):
        group = GroupParams()
        for arg in vars(args).items():
            if arg[0] in vars(self) or ("_" + arg[0]) in vars(self):
                setattr(group, arg[0], arg[1])
        return group


class ModelParams(ParamGroup):
    def __init__(self, parser, sentinel=False):
        self.sh_degree = 3
        self.feat_dim = 32
        self.n_offsets = 10
        self.voxel_size = 0.001  # if voxel_size<=0, using 1nn dist
        self.update_depth = 3
        self.update_init_factor = 16
        self.update_hierachy_factor = 4

        self.use_feat_bank = False
        self._source_path = ""
        self._model_path = ""
        self._images = "images"
        self._resolution = -1
        self._white_background = False
        self.data_device = "cuda"
        self.eval = False
        self.lod = 0

        self.appearance_dim = 32
        self.lowpoly = False
        self.ds = 1
        self.ratio = 1  # sampling the input point cloud
        self.undistorted = False

        self.add_opacity_dist = False
        self.add_cov_dist = False
        self.add_color_dist = False

        super().__init__(parser, "Loading Parameters", sentinel)

    def extract(self, args):
        g = super().extract(args)
        g.source_path = os.path.abspath(g.source_path)
        return g


class PipelineParams(ParamGroup):
    def __init__(self, parser):
        self.convert_SHs_python = False
        self.compute_cov3D_python = False
        self.debug = False
        super().__init__(parser, "Pipeline Parameters")


class OptimizationParams(ParamGroup):
    def __init__(self, parser):
        self.iterations = 30_000
        self.position_lr_init = 0.0
        self.position_lr_final = 0.0
        self.position_lr_delay_mult = 0.01
        self.position_lr_max_steps = 30_000
        self.offset_lr_init = 0.01
        self.offset_lr_final = 0.0001
        self.offset_lr_delay_mult = 0.01
        self.offset_lr_max_steps = 30_000
        self.feature_lr = 0.0075
        self.opacity_lr = 0.02
        self.scaling_lr = 0.007
        self.rotation_lr = 0.002
        self.mlp_opacity_lr_init = 0.002
        self.mlp_opacity_lr_final = 0.00002
        self.mlp_opacity_lr_delay_mult = 0.01
        self.mlp_opacity_lr_max_steps = 30_000
        self.mlp_cov_lr_init = 0.004
        self.mlp_cov_lr_final = 0.004
        self.mlp_cov_lr_delay_mult = 0.01
        self.mlp_cov_lr_max_steps = 30_000
        self.mlp_color_lr_init = 0.008
        self.mlp_color_lr_final = 0.00005
        self.mlp_color_lr_delay_mult = 0.01
        self.mlp_color_lr_max_steps = 30_000
        self.mlp_featurebank_lr_init = 0.01
        self.mlp_featurebank_lr_final = 0.00001
        self.mlp_featurebank_lr_delay_mult = 0.01
        self.mlp_featurebank_lr_max_steps = 30_000
        self.appearance_lr_init = 0.05
        self.appearance_lr_final = 0.0005
        self.appearance_lr_delay_mult = 0.01
        self.appearance_lr_max_steps = 30_000
        self.percent_dense = 0.01
        self.lambda_dssim = 0.2
        self.start_stat = 500
        self.update_from = 1500
        self.update_interval = 100
        self.update_until = 15_000
        self.min_opacity = 0.005
        self.success_threshold = 0.8
        self.densify_grad_threshold = 0.0002
        super().__init__(parser, "Optimization Parameters")


def cfg_args_text(argv):
    """train.py's parser (ModelParams, OptimizationParams, PipelineParams and its own options), then
    prepare_output_and_logger's str(Namespace(**vars(dataset))) with dataset = lp.extract(args)."""
    parser = ArgumentParser(description="Training script parameters")
    lp = ModelParams(parser)
    OptimizationParams(parser)
    PipelineParams(parser)
    parser.add_argument('--ip', type=str, default="127.0.0.1")
    parser.add_argument('--port', type=int, default=6009)
    parser.add_argument('--debug_from', type=int, default=-1)
    parser.add_argument('--detect_anomaly', action='store_true', default=False)
    parser.add_argument('--warmup', action='store_true', default=False)
    parser.add_argument('--use_wandb', action='store_true', default=False)
    parser.add_argument("--test_iterations", nargs="+", type=int, default=[30_000])
    parser.add_argument("--save_iterations", nargs="+", type=int, default=[30_000])
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--checkpoint_iterations", nargs="+", type=int, default=[])
    parser.add_argument("--start_checkpoint", type=str, default=None)
    parser.add_argument("--gpu", type=str, default='-1')
    args = parser.parse_args(argv)
    args.save_iterations.append(args.iterations)
    return str(Namespace(**vars(lp.extract(args))))


# --- scene/embedding.py (reference): the class lives in module scene.embedding, so TorchScript names
# it __torch__.scene.embedding.Embedding as in a real checkpoint ------------------------------------

class FieldComponent(nn.Module):
    def __init__(self, in_dim=None, out_dim=None) -> None:
        super().__init__()
        self.in_dim = in_dim
        self.out_dim = out_dim

    def build_nn_modules(self) -> None:
        pass


class Embedding(FieldComponent):
    def __init__(self, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.in_dim = in_dim
        self.out_dim = out_dim
        self.build_nn_modules()

    def build_nn_modules(self) -> None:
        self.embedding = torch.nn.Embedding(self.in_dim, self.out_dim)

    def forward(self, in_tensor):
        return self.embedding(in_tensor)


def _register_reference_module():
    scene = types.ModuleType("scene")
    embedding = types.ModuleType("scene.embedding")
    for cls in (FieldComponent, Embedding):
        cls.__module__ = "scene.embedding"
        setattr(embedding, cls.__name__, cls)
    scene.embedding = embedding
    sys.modules["scene"] = scene
    sys.modules["scene.embedding"] = embedding


_register_reference_module()


# --- the cases ---------------------------------------------------------------------------------------

CASES = {
    "default": dict(feat_dim=32, n_offsets=10, voxel_size=0.01, appearance_dim=0, use_feat_bank=False,
                    dist=False, iterations={7000: 24, 30000: 36}, mode="split", num_cams=0),
    "full": dict(feat_dim=16, n_offsets=5, voxel_size=0.005, appearance_dim=8, use_feat_bank=True,
                 dist=True, iterations={30000: 30}, mode="split", num_cams=6),
    # The default case's iteration_7000, saved with mode='unite' (same seed, same values).
    "unite": dict(feat_dim=32, n_offsets=10, voxel_size=0.01, appearance_dim=0, use_feat_bank=False,
                  dist=False, iterations={7000: 24}, mode="unite", num_cams=0, seed_case="default"),
}

VIEWS = 3  # cameras per case


def case_argv(name, c):
    argv = ["-s", "/data/scaffold_fixtures/" + name, "-m", "outputs/scaffold_fixtures/" + name,
            "--feat_dim", str(c["feat_dim"]), "--n_offsets", str(c["n_offsets"]),
            "--voxel_size", repr(c["voxel_size"]), "--appearance_dim", str(c["appearance_dim"]),
            "--update_init_factor", "16", "--eval"]
    if c["use_feat_bank"]:
        argv.append("--use_feat_bank")
    if c["dist"]:
        argv += ["--add_opacity_dist", "--add_cov_dist", "--add_color_dist"]
    return argv


class Model:
    """The GaussianModel state that save_ply / save_mlp_checkpoints write (scene/gaussian_model.py)."""

    def __init__(self, c, num_anchors, seed):
        torch.manual_seed(seed)
        rng = np.random.RandomState(seed)
        F, k, A = c["feat_dim"], c["n_offsets"], c["appearance_dim"]
        self.feat_dim, self.n_offsets, self.appearance_dim = F, k, A
        self.use_feat_bank = c["use_feat_bank"]
        self.add_opacity_dist = self.add_cov_dist = self.add_color_dist = c["dist"]
        self.opacity_dist_dim = self.cov_dist_dim = self.color_dist_dim = 1 if c["dist"] else 0
        self.rotation_activation = torch.nn.functional.normalize

        # Anchors on the voxel grid (voxelize_sample), distinct, in a 2 m box.
        v = c["voxel_size"]
        cells = set()
        anchors = []
        while len(anchors) < num_anchors:
            p = np.round(rng.uniform(-1.0, 1.0, 3) / v)
            if tuple(p) in cells:
                continue
            cells.add(tuple(p))
            anchors.append(p * v)
        self._anchor = torch.tensor(np.array(anchors), dtype=torch.float32)
        self._offset = torch.tensor(rng.normal(0.0, 1.5, (num_anchors, k, 3)), dtype=torch.float32)
        self._anchor_feat = torch.tensor(rng.normal(0.0, 0.6, (num_anchors, F)), dtype=torch.float32)
        self._scaling = torch.tensor(math.log(0.02) + rng.normal(0.0, 0.35, (num_anchors, 6)), dtype=torch.float32)
        rot = rng.normal(0.0, 0.3, (num_anchors, 4)) + np.array([1.0, 0.0, 0.0, 0.0])
        rot *= rng.uniform(0.5, 2.0, (num_anchors, 1))  # not normalised, as stored
        self._rotation = torch.tensor(rot, dtype=torch.float32)
        self._opacity = torch.tensor(np.log(0.1 / 0.9) + rng.normal(0.0, 0.5, (num_anchors, 1)), dtype=torch.float32)

        # The MLPs of GaussianModel.__init__ (PyTorch default initialisation).
        if self.use_feat_bank:
            self.mlp_feature_bank = nn.Sequential(
                nn.Linear(3 + 1, F), nn.ReLU(True), nn.Linear(F, 3), nn.Softmax(dim=1))
        self.mlp_opacity = nn.Sequential(
            nn.Linear(F + 3 + self.opacity_dist_dim, F), nn.ReLU(True), nn.Linear(F, k), nn.Tanh())
        self.mlp_cov = nn.Sequential(
            nn.Linear(F + 3 + self.cov_dist_dim, F), nn.ReLU(True), nn.Linear(F, 7 * k))
        self.mlp_color = nn.Sequential(
            nn.Linear(F + 3 + self.color_dist_dim + A, F), nn.ReLU(True), nn.Linear(F, 3 * k), nn.Sigmoid())
        self.embedding_appearance = Embedding(c["num_cams"], A) if A > 0 else None
        self._bias_opacity(rng)

    def _bias_opacity(self, rng):
        """Shifts the opacity MLP's output bias so that about 45 % of the neural Gaussians seen from
        the box's surroundings are kept (a trained model keeps a fraction, not all or none)."""
        with torch.no_grad():
            dirs = torch.tensor(rng.normal(0.0, 1.0, (self._anchor.shape[0], 3)), dtype=torch.float32)
            dirs = dirs / dirs.norm(dim=1, keepdim=True)
            x = [self._anchor_feat, dirs]
            if self.add_opacity_dist:
                x.append(torch.full((self._anchor.shape[0], 1), 2.5))
            out = self.mlp_opacity[2](self.mlp_opacity[1](self.mlp_opacity[0](torch.cat(x, 1))))
            self.mlp_opacity[2].bias -= torch.quantile(out, 0.55, dim=0)

    # gaussian_model.py properties used by generate_neural_gaussians
    @property
    def get_anchor(self):
        return self._anchor

    @property
    def get_scaling(self):
        return 1.0 * torch.exp(self._scaling)

    @property
    def get_rotation(self):
        return self.rotation_activation(self._rotation)

    def construct_list_of_attributes(self):
        l = ['x', 'y', 'z', 'nx', 'ny', 'nz']
        for i in range(self._offset.shape[1] * self._offset.shape[2]):
            l.append('f_offset_{}'.format(i))
        for i in range(self._anchor_feat.shape[1]):
            l.append('f_anchor_feat_{}'.format(i))
        l.append('opacity')
        for i in range(self._scaling.shape[1]):
            l.append('scale_{}'.format(i))
        for i in range(self._rotation.shape[1]):
            l.append('rot_{}'.format(i))
        return l

    def save_ply(self, path):
        """GaussianModel.save_ply; PlyData([el]).write(path) replaced by the bytes plyfile writes."""
        os.makedirs(os.path.dirname(path), exist_ok=True)
        anchor = self._anchor.detach().cpu().numpy()
        normals = np.zeros_like(anchor)
        anchor_feat = self._anchor_feat.detach().cpu().numpy()
        offset = self._offset.detach().transpose(1, 2).flatten(start_dim=1).contiguous().cpu().numpy()
        opacities = self._opacity.detach().cpu().numpy()
        scale = self._scaling.detach().cpu().numpy()
        rotation = self._rotation.detach().cpu().numpy()
        names = self.construct_list_of_attributes()
        dtype_full = [(attribute, '<f4') for attribute in names]
        elements = np.empty(anchor.shape[0], dtype=dtype_full)
        attributes = np.concatenate((anchor, normals, offset, anchor_feat, opacities, scale, rotation), axis=1)
        elements[:] = list(map(tuple, attributes))
        header = "ply\nformat binary_little_endian 1.0\nelement vertex {}\n".format(anchor.shape[0])
        header += "".join("property float {}\n".format(n) for n in names) + "end_header\n"
        with open(path, "wb") as f:
            f.write(header.encode("ascii"))
            f.write(elements.tobytes())

    def save_mlp_checkpoints(self, path, mode='split'):
        """GaussianModel.save_mlp_checkpoints, without .cuda()."""
        os.makedirs(path, exist_ok=True)
        if mode == 'split':
            self.mlp_opacity.eval()
            opacity_mlp = torch.jit.trace(self.mlp_opacity, (torch.rand(1, self.feat_dim + 3 + self.opacity_dist_dim)))
            opacity_mlp.save(os.path.join(path, 'opacity_mlp.pt'))
            self.mlp_opacity.train()

            self.mlp_cov.eval()
            cov_mlp = torch.jit.trace(self.mlp_cov, (torch.rand(1, self.feat_dim + 3 + self.cov_dist_dim)))
            cov_mlp.save(os.path.join(path, 'cov_mlp.pt'))
            self.mlp_cov.train()

            self.mlp_color.eval()
            color_mlp = torch.jit.trace(self.mlp_color, (torch.rand(
                1, self.feat_dim + 3 + self.color_dist_dim + self.appearance_dim)))
            color_mlp.save(os.path.join(path, 'color_mlp.pt'))
            self.mlp_color.train()

            if self.use_feat_bank:
                self.mlp_feature_bank.eval()
                feature_bank_mlp = torch.jit.trace(self.mlp_feature_bank, (torch.rand(1, 3 + 1)))
                feature_bank_mlp.save(os.path.join(path, 'feature_bank_mlp.pt'))
                self.mlp_feature_bank.train()

            if self.appearance_dim:
                self.embedding_appearance.eval()
                emd = torch.jit.trace(self.embedding_appearance, (torch.zeros((1,), dtype=torch.long)))
                emd.save(os.path.join(path, 'embedding_appearance.pt'))
                self.embedding_appearance.train()
        elif mode == 'unite':
            if self.use_feat_bank:
                torch.save({
                    'opacity_mlp': self.mlp_opacity.state_dict(),
                    'cov_mlp': self.mlp_cov.state_dict(),
                    'color_mlp': self.mlp_color.state_dict(),
                    'feature_bank_mlp': self.mlp_feature_bank.state_dict(),
                    'appearance': self.embedding_appearance.state_dict()
                }, os.path.join(path, 'checkpoints.pth'))
            elif self.appearance_dim > 0:
                torch.save({
                    'opacity_mlp': self.mlp_opacity.state_dict(),
                    'cov_mlp': self.mlp_cov.state_dict(),
                    'color_mlp': self.mlp_color.state_dict(),
                    'appearance': self.embedding_appearance.state_dict()
                }, os.path.join(path, 'checkpoints.pth'))
            else:
                torch.save({
                    'opacity_mlp': self.mlp_opacity.state_dict(),
                    'cov_mlp': self.mlp_cov.state_dict(),
                    'color_mlp': self.mlp_color.state_dict(),
                }, os.path.join(path, 'checkpoints.pth'))
        else:
            raise NotImplementedError


# --- loading back, as the reference's Scene does (load_ply_sparse_gaussian, load_mlp_checkpoints) ----

def read_ply(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode("ascii").splitlines()
    count = int(next(l for l in lines if l.startswith("element vertex")).split()[2])
    names = [l.split()[2] for l in lines if l.startswith("property float")]
    arr = np.frombuffer(data[end:], dtype=[(n, '<f4') for n in names], count=count)
    return names, arr


class LoadedModel:
    def __init__(self, folder, c):
        names, el = read_ply(os.path.join(folder, "point_cloud.ply"))

        def by_prefix(prefix):
            sel = sorted([n for n in names if n.startswith(prefix)], key=lambda x: int(x.split('_')[-1]))
            return np.stack([np.asarray(el[n]) for n in sel], axis=1).astype(np.float32)

        anchor = np.stack([el["x"], el["y"], el["z"]], axis=1).astype(np.float32)
        offsets = by_prefix("f_offset").reshape((anchor.shape[0], 3, -1))
        self._anchor = torch.tensor(anchor)
        self._offset = torch.tensor(offsets).transpose(1, 2).contiguous()
        self._anchor_feat = torch.tensor(by_prefix("f_anchor_feat"))
        self._scaling = torch.tensor(by_prefix("scale_"))
        self._rotation = torch.tensor(by_prefix("rot"))
        self._opacity = torch.tensor(np.asarray(el["opacity"])[:, None].astype(np.float32))
        self.feat_dim, self.n_offsets, self.appearance_dim = c["feat_dim"], c["n_offsets"], c["appearance_dim"]
        self.use_feat_bank = c["use_feat_bank"]
        self.add_opacity_dist = self.add_cov_dist = self.add_color_dist = c["dist"]
        self.rotation_activation = torch.nn.functional.normalize
        if c["mode"] == "split":
            self.mlp_opacity = torch.jit.load(os.path.join(folder, 'opacity_mlp.pt'))
            self.mlp_cov = torch.jit.load(os.path.join(folder, 'cov_mlp.pt'))
            self.mlp_color = torch.jit.load(os.path.join(folder, 'color_mlp.pt'))
            if self.use_feat_bank:
                self.mlp_feature_bank = torch.jit.load(os.path.join(folder, 'feature_bank_mlp.pt'))
            if self.appearance_dim > 0:
                self.embedding_appearance = torch.jit.load(os.path.join(folder, 'embedding_appearance.pt'))
        else:
            fresh = Model(c, 1, 0)
            checkpoint = torch.load(os.path.join(folder, 'checkpoints.pth'))
            fresh.mlp_opacity.load_state_dict(checkpoint['opacity_mlp'])
            fresh.mlp_cov.load_state_dict(checkpoint['cov_mlp'])
            fresh.mlp_color.load_state_dict(checkpoint['color_mlp'])
            if self.use_feat_bank:
                fresh.mlp_feature_bank.load_state_dict(checkpoint['feature_bank_mlp'])
            if self.appearance_dim > 0:
                fresh.embedding_appearance.load_state_dict(checkpoint['appearance'])
            self.mlp_opacity, self.mlp_cov, self.mlp_color = fresh.mlp_opacity, fresh.mlp_cov, fresh.mlp_color
            self.mlp_feature_bank = getattr(fresh, "mlp_feature_bank", None)
            self.embedding_appearance = fresh.embedding_appearance
        for m in (self.mlp_opacity, self.mlp_cov, self.mlp_color, getattr(self, "mlp_feature_bank", None),
                  getattr(self, "embedding_appearance", None)):
            if m is not None:
                m.eval()

    get_anchor = Model.get_anchor
    get_scaling = Model.get_scaling
    get_rotation = Model.get_rotation

    @property
    def get_featurebank_mlp(self):
        return self.mlp_feature_bank

    @property
    def get_opacity_mlp(self):
        return self.mlp_opacity

    @property
    def get_cov_mlp(self):
        return self.mlp_cov

    @property
    def get_color_mlp(self):
        return self.mlp_color

    @property
    def get_appearance(self):
        return self.embedding_appearance

    def state(self):
        """Named stored tensors, for reference_values.json."""
        out = {"anchor": self._anchor, "offset": self._offset, "anchor_feat": self._anchor_feat,
               "scaling": self._scaling, "rotation": self._rotation, "opacity": self._opacity}
        mlps = {"opacity_mlp": self.mlp_opacity, "cov_mlp": self.mlp_cov, "color_mlp": self.mlp_color}
        if self.use_feat_bank:
            mlps["feature_bank_mlp"] = self.mlp_feature_bank
        for name, m in mlps.items():
            sd = m.state_dict()
            for key in ("0.weight", "0.bias", "2.weight", "2.bias"):
                out[name + "." + key] = sd[key]
        if self.appearance_dim > 0:
            out["appearance.embedding.weight"] = self.embedding_appearance.state_dict()["embedding.weight"]
        return out


# --- gaussian_renderer/__init__.py: generate_neural_gaussians (reference), copied -------------------

def repeat_n_k(t, k):
    """einops.repeat(t, 'n (c) -> (n k) (c)', k=k)."""
    return torch.repeat_interleave(t, k, dim=0)


def generate_neural_gaussians(viewpoint_camera, pc, visible_mask=None, is_training=False):
    if visible_mask is None:
        visible_mask = torch.ones(pc.get_anchor.shape[0], dtype=torch.bool, device=pc.get_anchor.device)

    feat = pc._anchor_feat[visible_mask]
    anchor = pc.get_anchor[visible_mask]
    grid_offsets = pc._offset[visible_mask]
    grid_scaling = pc.get_scaling[visible_mask]

    ob_view = anchor - viewpoint_camera.camera_center
    ob_dist = ob_view.norm(dim=1, keepdim=True)
    ob_view = ob_view / ob_dist

    if pc.use_feat_bank:
        cat_view = torch.cat([ob_view, ob_dist], dim=1)
        bank_weight = pc.get_featurebank_mlp(cat_view).unsqueeze(dim=1)  # [n, 1, 3]
        feat = feat.unsqueeze(dim=-1)
        feat = feat[:, ::4, :1].repeat([1, 4, 1]) * bank_weight[:, :, :1] + \
            feat[:, ::2, :1].repeat([1, 2, 1]) * bank_weight[:, :, 1:2] + \
            feat[:, ::1, :1] * bank_weight[:, :, 2:]
        feat = feat.squeeze(dim=-1)  # [n, c]

    cat_local_view = torch.cat([feat, ob_view, ob_dist], dim=1)  # [N, c+3+1]
    cat_local_view_wodist = torch.cat([feat, ob_view], dim=1)  # [N, c+3]
    if pc.appearance_dim > 0:
        camera_indicies = torch.ones_like(cat_local_view[:, 0], dtype=torch.long,
                                          device=ob_dist.device) * viewpoint_camera.uid
        appearance = pc.get_appearance(camera_indicies)

    if pc.add_opacity_dist:
        neural_opacity = pc.get_opacity_mlp(cat_local_view)  # [N, k]
    else:
        neural_opacity = pc.get_opacity_mlp(cat_local_view_wodist)

    neural_opacity = neural_opacity.reshape([-1, 1])
    mask = (neural_opacity > 0.0)
    mask = mask.view(-1)
    opacity = neural_opacity[mask]

    if pc.appearance_dim > 0:
        if pc.add_color_dist:
            color = pc.get_color_mlp(torch.cat([cat_local_view, appearance], dim=1))
        else:
            color = pc.get_color_mlp(torch.cat([cat_local_view_wodist, appearance], dim=1))
    else:
        if pc.add_color_dist:
            color = pc.get_color_mlp(cat_local_view)
        else:
            color = pc.get_color_mlp(cat_local_view_wodist)
    color = color.reshape([anchor.shape[0] * pc.n_offsets, 3])

    if pc.add_cov_dist:
        scale_rot = pc.get_cov_mlp(cat_local_view)
    else:
        scale_rot = pc.get_cov_mlp(cat_local_view_wodist)
    scale_rot = scale_rot.reshape([anchor.shape[0] * pc.n_offsets, 7])

    offsets = grid_offsets.view([-1, 3])

    concatenated = torch.cat([grid_scaling, anchor], dim=-1)
    concatenated_repeated = repeat_n_k(concatenated, pc.n_offsets)
    concatenated_all = torch.cat([concatenated_repeated, color, scale_rot, offsets], dim=-1)
    masked = concatenated_all[mask]
    scaling_repeat, repeat_anchor, color, scale_rot, offsets = masked.split([6, 3, 3, 7, 3], dim=-1)

    scaling = scaling_repeat[:, 3:] * torch.sigmoid(scale_rot[:, :3])
    rot = pc.rotation_activation(scale_rot[:, 3:7])

    offsets = offsets * scaling_repeat[:, :3]
    xyz = repeat_anchor + offsets

    if is_training:
        return xyz, color, opacity, scaling, rot, neural_opacity, mask
    else:
        return xyz, color, opacity, scaling, rot


# --- cameras: scene/cameras.py + utils/graphics_utils.py (reference) ---------------------------------

def qvec2rotmat(qvec):
    return np.array([
        [1 - 2 * qvec[2]**2 - 2 * qvec[3]**2,
         2 * qvec[1] * qvec[2] - 2 * qvec[0] * qvec[3],
         2 * qvec[3] * qvec[1] + 2 * qvec[0] * qvec[2]],
        [2 * qvec[1] * qvec[2] + 2 * qvec[0] * qvec[3],
         1 - 2 * qvec[1]**2 - 2 * qvec[3]**2,
         2 * qvec[2] * qvec[3] - 2 * qvec[0] * qvec[1]],
        [2 * qvec[3] * qvec[1] - 2 * qvec[0] * qvec[2],
         2 * qvec[2] * qvec[3] + 2 * qvec[0] * qvec[1],
         1 - 2 * qvec[1]**2 - 2 * qvec[2]**2]])


def rotmat2qvec(R):
    Rxx, Ryx, Rzx, Rxy, Ryy, Rzy, Rxz, Ryz, Rzz = R.flat
    K = np.array([
        [Rxx - Ryy - Rzz, 0, 0, 0],
        [Ryx + Rxy, Ryy - Rxx - Rzz, 0, 0],
        [Rzx + Rxz, Rzy + Ryz, Rzz - Rxx - Ryy, 0],
        [Ryz - Rzy, Rzx - Rxz, Rxy - Ryx, Rxx + Ryy + Rzz]]) / 3.0
    eigvals, eigvecs = np.linalg.eigh(K)
    qvec = eigvecs[[3, 0, 1, 2], np.argmax(eigvals)]
    if qvec[0] < 0:
        qvec *= -1
    return qvec


def getWorld2View2(R, t, translate=np.array([.0, .0, .0]), scale=1.0):
    Rt = np.zeros((4, 4))
    Rt[:3, :3] = R.transpose()
    Rt[:3, 3] = t
    Rt[3, 3] = 1.0
    C2W = np.linalg.inv(Rt)
    cam_center = C2W[:3, 3]
    cam_center = (cam_center + translate) * scale
    C2W[:3, 3] = cam_center
    Rt = np.linalg.inv(C2W)
    return np.float32(Rt)


def getProjectionMatrix(znear, zfar, fovX, fovY):
    tanHalfFovY = math.tan((fovY / 2))
    tanHalfFovX = math.tan((fovX / 2))
    top = tanHalfFovY * znear
    bottom = -top
    right = tanHalfFovX * znear
    left = -right
    P = torch.zeros(4, 4)
    z_sign = 1.0
    P[0, 0] = 2.0 * znear / (right - left)
    P[1, 1] = 2.0 * znear / (top - bottom)
    P[0, 2] = (right + left) / (right - left)
    P[1, 2] = (top + bottom) / (top - bottom)
    P[3, 2] = z_sign
    P[2, 2] = z_sign * zfar / (zfar - znear)
    P[2, 3] = -(zfar * znear) / (zfar - znear)
    return P


def focal2fov(focal, pixels):
    return 2 * math.atan(pixels / (2 * focal))


class Camera:
    """scene/cameras.py Camera, from a COLMAP-style (qvec, tvec) and a pinhole: R is stored transposed
    (dataset_readers: R = np.transpose(qvec2rotmat(qvec)), T = tvec)."""

    def __init__(self, qvec, tvec, width, height, fx, fy, uid):
        self.uid = uid
        self.R = np.transpose(qvec2rotmat(qvec))
        self.T = np.array(tvec)
        self.FoVx = focal2fov(fx, width)
        self.FoVy = focal2fov(fy, height)
        self.image_width, self.image_height = width, height
        self.zfar, self.znear = 100.0, 0.01
        self.world_view_transform = torch.tensor(getWorld2View2(self.R, self.T)).transpose(0, 1)
        self.projection_matrix = getProjectionMatrix(znear=self.znear, zfar=self.zfar, fovX=self.FoVx,
                                                     fovY=self.FoVy).transpose(0, 1)
        self.full_proj_transform = (self.world_view_transform.unsqueeze(0).bmm(
            self.projection_matrix.unsqueeze(0))).squeeze(0)
        self.camera_center = self.world_view_transform.inverse()[3, :3]


# --- prefilter_voxel: diff-gaussian-rasterization's filter_preprocessCUDA, in float32 -----------------

BLOCK = 16


def rect_visible(px, py, radius, width, height):
    """auxiliary.h getRect on the 16x16 tile grid (C casts truncate toward zero); visible iff the rect
    covers at least one tile. Scalar Python floats."""
    gx, gy = (width + BLOCK - 1) // BLOCK, (height + BLOCK - 1) // BLOCK
    rmin_x = min(gx, max(0, int((px - radius) / BLOCK)))
    rmin_y = min(gy, max(0, int((py - radius) / BLOCK)))
    rmax_x = min(gx, max(0, int((px + radius + BLOCK - 1) / BLOCK)))
    rmax_y = min(gy, max(0, int((py + radius + BLOCK - 1) / BLOCK)))
    return (rmax_x - rmin_x) * (rmax_y - rmin_y) != 0


def f32(x):
    return torch.tensor(x, dtype=torch.float32)


def prefilter(cam, pc):
    """radii > 0 of rasterizer.visible_filter(means3D=anchor, scales=exp(s[:, :3]),
    rotations=normalize(rot)), step by step in float32. Returns (visible mask, per-anchor details for the
    robustness check)."""
    n = pc.get_anchor.shape[0]
    W, H = cam.image_width, cam.image_height
    tan_fovx = f32(math.tan(cam.FoVx * 0.5))
    tan_fovy = f32(math.tan(cam.FoVy * 0.5))
    focal_y = f32(H) / (f32(2.0) * tan_fovy)
    focal_x = f32(W) / (f32(2.0) * tan_fovx)
    view = cam.world_view_transform.reshape(-1)  # column-major 4x4 as the kernel reads it
    proj = cam.full_proj_transform.reshape(-1)
    scales = pc.get_scaling[:, :3]
    rots = pc.get_rotation
    visible = torch.zeros(n, dtype=torch.bool)
    details = []
    for i in range(n):
        p = pc.get_anchor[i]
        # in_frustum: transformPoint4x4 / transformPoint4x3
        p_hom = [proj[0 + c] * p[0] + proj[4 + c] * p[1] + proj[8 + c] * p[2] + proj[12 + c] for c in range(4)]
        p_w = f32(1.0) / (p_hom[3] + f32(0.0000001))
        p_proj = [p_hom[c] * p_w for c in range(3)]
        t = [view[0 + c] * p[0] + view[4 + c] * p[1] + view[8 + c] * p[2] + view[12 + c] for c in range(3)]
        d = {"z": float(t[2])}
        details.append(d)
        if not (t[2] > f32(0.2)):
            continue
        # computeCov3D(scale, 1, rot): Sigma = (S R)^T (S R) in glm's column-major terms
        s = scales[i]
        r, x, y, z = rots[i]
        R = torch.stack([
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - r * z), 2 * (x * z + r * y)]),
            torch.stack([2 * (x * y + r * z), 1 - 2 * (x * x + z * z), 2 * (y * z - r * x)]),
            torch.stack([2 * (x * z - r * y), 2 * (y * z + r * x), 1 - 2 * (x * x + y * y)])])
        M = torch.diag(s) @ R.T  # glm: M = S * R with R's constructor arguments as columns
        Sigma = M.T @ M
        # computeCov2D
        limx = f32(1.3) * tan_fovx
        limy = f32(1.3) * tan_fovy
        txtz = t[0] / t[2]
        tytz = t[1] / t[2]
        tx = torch.clamp(txtz, -limx, limx) * t[2]
        ty = torch.clamp(tytz, -limy, limy) * t[2]
        tz = t[2]
        J = torch.stack([
            torch.stack([focal_x / tz, f32(0.0), -(focal_x * tx) / (tz * tz)]),
            torch.stack([f32(0.0), focal_y / tz, -(focal_y * ty) / (tz * tz)]),
            torch.zeros(3)])
        Wm = torch.stack([torch.stack([view[0], view[4], view[8]]),
                          torch.stack([view[1], view[5], view[9]]),
                          torch.stack([view[2], view[6], view[10]])])  # rotation of cam_from_world
        T = J @ Wm
        cov = T @ Sigma @ T.T
        a, b, cc = cov[0, 0] + f32(0.3), cov[0, 1], cov[1, 1] + f32(0.3)
        det = a * cc - b * b
        if det == 0.0:
            continue
        mid = f32(0.5) * (a + cc)
        lambda1 = mid + torch.sqrt(torch.clamp(mid * mid - det, min=0.1))
        lambda2 = mid - torch.sqrt(torch.clamp(mid * mid - det, min=0.1))
        radius = float(torch.ceil(f32(3.0) * torch.sqrt(torch.maximum(lambda1, lambda2))))
        # ndc2Pix: ((v + 1.0) * S - 1.0) * 0.5, in double on the device (1.0 is a double literal)
        px = float(np.float32(((float(p_proj[0]) + 1.0) * W - 1.0) * 0.5))
        py = float(np.float32(((float(p_proj[1]) + 1.0) * H - 1.0) * 0.5))
        d.update(px=px, py=py, radius=radius, det=float(det), lambda1=float(lambda1))
        visible[i] = rect_visible(px, py, radius, W, H)
    return visible, details


def check_robust(cam, pc, cam_json, visible, details):
    """True when every anchor's visibility is the same under the pinhole formula (u = fx x / z + cx) in
    double, the NDC formula in float, either radius rounding and +-0.02 px of jitter, and no anchor is
    within 1e-3 of the 0.2 depth cut."""
    Rw = qvec2rotmat(cam_json["cam_from_world"]["qvec"])
    tw = np.array(cam_json["cam_from_world"]["tvec"])
    fx, fy, cx, cy = cam_json["fx"], cam_json["fy"], cam_json["cx"], cam_json["cy"]
    W, H = cam_json["width"], cam_json["height"]
    tanx, tany = W / (2 * fx), H / (2 * fy)
    for i, d in enumerate(details):
        if abs(d["z"] - 0.2) < 1e-3:
            return False
        if d["z"] <= 0.2:
            continue
        p = pc.get_anchor[i].double().numpy()
        xc = Rw @ p + tw
        u, v = fx * xc[0] / xc[2] + cx, fy * xc[1] / xc[2] + cy
        if abs(u - d["px"]) > 1e-2 or abs(v - d["py"]) > 1e-2:
            return False
        # radius in double, same EWA formula
        s = np.exp(pc._scaling[i, :3].double().numpy())
        q = pc._rotation[i].double().numpy()
        q = q / np.linalg.norm(q)
        Rq = qvec2rotmat(q)
        Sigma = Rq @ np.diag(s * s) @ Rq.T
        tx = np.clip(xc[0] / xc[2], -1.3 * tanx, 1.3 * tanx) * xc[2]
        ty = np.clip(xc[1] / xc[2], -1.3 * tany, 1.3 * tany) * xc[2]
        J = np.array([[fx / xc[2], 0, -fx * tx / xc[2]**2], [0, fy / xc[2], -fy * ty / xc[2]**2]])
        cov = J @ Rw @ Sigma @ Rw.T @ J.T + 0.3 * np.eye(2)
        det = np.linalg.det(cov)
        mid = 0.5 * (cov[0, 0] + cov[1, 1])
        three_sigma = 3 * math.sqrt(mid + math.sqrt(max(0.1, mid * mid - det)))
        if abs(three_sigma - round(three_sigma)) < 1e-3:
            return False
        radius64 = math.ceil(three_sigma)
        for radius in (d["radius"], radius64):
            for du in (-0.02, 0.0, 0.02):
                for dv in (-0.02, 0.0, 0.02):
                    if rect_visible(u + du, v + dv, radius, W, H) != bool(visible[i]):
                        return False
    return True


def look_at(centre, target, up):
    z = target - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])  # rows: camera axes in world (OpenCV: x right, y down, z forward)


def draw_camera(rng, index, num_cams):
    """Camera index 0 inside the anchor box (anchors behind it), the others around it at 2.2-3.5 m;
    fields of view from 35 to 60 degrees, so some anchors fall outside the image."""
    if index == 0:
        centre = rng.uniform(-0.3, 0.3, 3)
    else:
        d = rng.normal(0.0, 1.0, 3)
        centre = d / np.linalg.norm(d) * rng.uniform(2.2, 3.5)
    target = rng.uniform(-0.7, 0.7, 3)
    if index == 0:
        target = centre + rng.normal(0.0, 1.0, 3)
    up = np.array([0.0, -1.0, 0.0]) + rng.normal(0.0, 0.2, 3)
    R = look_at(centre, target, up)
    qvec = rotmat2qvec(R)
    qvec /= np.linalg.norm(qvec)
    R = qvec2rotmat(qvec)
    tvec = -R @ centre
    width, height = [(160, 120), (144, 112), (176, 128), (160, 96)][index % 4]
    fx = width / (2 * math.tan(math.radians(rng.uniform(35, 60)) / 2))
    fy = fx * rng.uniform(0.98, 1.02)
    cam_json = {"width": width, "height": height, "fx": fx, "fy": fy,
                "cx": (width - 1) / 2.0, "cy": (height - 1) / 2.0,
                "cam_from_world": {"qvec": [float(q) for q in qvec], "tvec": [float(t) for t in tvec]}}
    uid = int(rng.randint(0, num_cams)) if num_cams > 0 else -1
    return cam_json, uid


def fmt(x):
    return "%.9g" % np.float32(x)


def write_view(out_dir, c_index, cam_json, uid, pc, visible):
    cam = Camera(cam_json["cam_from_world"]["qvec"], cam_json["cam_from_world"]["tvec"],
                 cam_json["width"], cam_json["height"], cam_json["fx"], cam_json["fy"], max(uid, 0))
    with torch.no_grad():
        xyz, color, opacity, scaling, rot, neural_opacity, mask = generate_neural_gaussians(cam, pc, visible, is_training=True)
    k = pc.n_offsets
    vis_idx = torch.nonzero(visible).view(-1)
    elements = (vis_idx[:, None] * k + torch.arange(k)[None, :]).reshape(-1)[mask]
    base = "view_%d" % c_index
    with open(os.path.join(out_dir, base + ".camera.json"), "w") as f:
        json.dump(cam_json, f, indent=2)
        f.write("\n")
    with open(os.path.join(out_dir, base + ".visible.txt"), "w") as f:
        f.write("".join("%d\n" % int(i) for i in vis_idx))
    rows = ["element,x,y,z,opacity,scale_x,scale_y,scale_z,qw,qx,qy,qz,r,g,b"]
    for n in range(xyz.shape[0]):
        values = list(xyz[n]) + [opacity[n, 0]] + list(scaling[n]) + list(rot[n]) + list(color[n])
        rows.append(",".join([str(int(elements[n]))] + [fmt(v) for v in values]))
    with open(os.path.join(out_dir, base + ".csv"), "w") as f:
        f.write("\n".join(rows) + "\n")
    return {"camera": base + ".camera.json", "appearance_index": uid}, neural_opacity.view(-1), mask


def reference_values(pc, iteration, num_anchors):
    """A few stored values (taken from the files as the reference loads them), by name and flat index
    into the torch tensor of that name (row-major)."""
    picks = {}
    for name, t in pc.state().items():
        flat = t.detach().reshape(-1)
        n = flat.numel()
        idx = sorted({0, 1, 7 % n, 37 % n, n // 2, n - 1})
        picks[name] = {"shape": list(t.shape), "values": {str(i): float(flat[i]) for i in idx}}
    return {"iteration": iteration, "num_anchors": num_anchors, "tensors": picks}


def make_case(name, c):
    case_dir = os.path.join(ROOT, name)
    shutil.rmtree(case_dir, ignore_errors=True)
    os.makedirs(case_dir)
    with open(os.path.join(case_dir, "cfg_args"), "w") as f:
        f.write(cfg_args_text(case_argv(name, c)))
    seed_base = sum(ord(ch) for ch in c.get("seed_case", name))
    refs = []
    for iteration, num_anchors in sorted(c["iterations"].items()):
        folder = os.path.join(case_dir, "point_cloud", "iteration_%d" % iteration)
        model = Model(c, num_anchors, seed_base * 100003 + iteration)
        model.save_ply(os.path.join(folder, "point_cloud.ply"))
        model.save_mlp_checkpoints(folder, c["mode"])
        refs.append(reference_values(LoadedModel(folder, c), iteration, num_anchors))
    expected = os.path.join(case_dir, "expected")
    os.makedirs(expected)
    with open(os.path.join(expected, "reference_values.json"), "w") as f:
        json.dump({"iterations": refs}, f, indent=1)
        f.write("\n")

    # Views of the highest iteration, as loaded back from the files.
    top = max(c["iterations"])
    pc = LoadedModel(os.path.join(case_dir, "point_cloud", "iteration_%d" % top), c)
    rng = np.random.RandomState(seed_base + top)
    views, kept, total = [], 0, 0
    behind = outside = 0
    for v in range(VIEWS):
        for attempt in range(200):
            cam_json, uid = draw_camera(rng, v, c["num_cams"])
            cam = Camera(cam_json["cam_from_world"]["qvec"], cam_json["cam_from_world"]["tvec"],
                         cam_json["width"], cam_json["height"], cam_json["fx"], cam_json["fy"], max(uid, 0))
            with torch.no_grad():
                visible, details = prefilter(cam, pc)
            if int(visible.sum()) < 6 or not check_robust(cam, pc, cam_json, visible, details):
                continue
            with torch.no_grad():
                _, _, _, _, _, neural_opacity, _ = generate_neural_gaussians(cam, pc, visible, is_training=True)
            if float(neural_opacity.abs().min()) < 1e-4:  # keep the tanh > 0 test unambiguous
                continue
            break
        else:
            raise RuntimeError("%s: no robust camera %d after 200 draws" % (name, v))
        entry, neural_opacity, mask = write_view(expected, v, cam_json, uid, pc, visible)
        views.append(entry)
        kept += int(mask.sum())
        total += mask.numel()
        behind += sum(1 for d in details if d["z"] <= 0.2)
        outside += sum(1 for i, d in enumerate(details) if d["z"] > 0.2 and not visible[i])
    assert behind > 0 and outside > 0, (name, behind, outside)
    fraction = kept / total
    assert 0.3 <= fraction <= 0.6, (name, fraction)
    with open(os.path.join(expected, "views.json"), "w") as f:
        json.dump(views, f, indent=2)
        f.write("\n")
    print("%s: %d views, %d of %d neural Gaussians kept (%.0f %%), %d behind / %d outside" %
          (name, len(views), kept, total, 100 * fraction, behind, outside))


def main():
    torch.set_num_threads(1)  # identical float sums run to run
    for name, c in CASES.items():
        make_case(name, c)


if __name__ == "__main__":
    # TorchScript's debug tables record the tracing frames' file names, and Python gives a script an
    # absolute one: run this file's code again under its repository-relative name, so that the bytes
    # do not depend on where the checkout lives.
    if globals().get("_RELATIVE_RUN"):
        main()
    else:
        with open(os.path.abspath(__file__)) as source:
            code = compile(source.read(), "tools/make_scaffold_fixtures.py", "exec")
        exec(code, {"__name__": "__main__", "__file__": os.path.abspath(__file__), "_RELATIVE_RUN": True})
