"""XGBoost's trees as numpy arrays, evaluated all at once: PaIML's online prediction.

A model's boosters are read from their own UBJ files with XGBoost and then laid out here as one
ensemble: per tree the split feature, threshold, children and default direction of every node
(leaves point to themselves). One prediction walks every tree of the three weights together,
one level per step, ``depth`` steps in all, with XGBoost's rules: a split sends a feature value
``x < threshold`` (in single precision) left, a missing one its default way. Why not
``Booster.inplace_predict``: on one thread each call costs a fixed overhead of a few hundred
microseconds (the array interface, the configuration and the predictor set up per call), three
calls a control step; the walk here is a few tens of microseconds. :meth:`TreeEnsemble.check`
compares it with XGBoost's own prediction when a model is loaded.
"""

from __future__ import annotations

import json

import numpy as np


class TreeEnsemble:
    """The trees of several single-output regression boosters (one per output)."""

    def __init__(self, boosters):
        trees, outputs, self.base = [], [], []
        for k, booster in enumerate(boosters):
            learner = json.loads(bytes(booster.save_raw("json")))["learner"]
            if learner["gradient_booster"]["name"] != "gbtree" or learner["objective"]["name"] != "reg:squarederror":
                raise ValueError("only gbtree boosters with the reg:squarederror objective are laid out")
            # A number, or a list of one per target ("[6.277064E0]"): JSON either way.
            self.base.append(float(np.ravel(json.loads(learner["learner_model_param"]["base_score"]))[0]))
            for tree in learner["gradient_booster"]["model"]["trees"]:
                if any(tree["split_type"]):
                    raise ValueError("categorical splits are not supported")
                trees.append(tree)
                outputs.append(k)
        n = max(len(t["left_children"]) for t in trees)
        shape = (len(trees), n)
        self.feature = np.zeros(shape, dtype=np.intp)
        self.threshold = np.zeros(shape, dtype=np.float32)
        self.left, self.right = np.zeros(shape, dtype=np.intp), np.zeros(shape, dtype=np.intp)
        self.default_left = np.zeros(shape, dtype=bool)
        self.value = np.zeros(shape, dtype=np.float64)
        for i, t in enumerate(trees):
            m = len(t["left_children"])
            left, right = np.array(t["left_children"]), np.array(t["right_children"])
            leaf = left < 0
            own = np.arange(m)
            self.left[i, :m], self.right[i, :m] = np.where(leaf, own, left), np.where(leaf, own, right)
            self.feature[i, :m] = np.where(leaf, 0, t["split_indices"])
            self.threshold[i, :m] = np.where(leaf, 0.0, t["split_conditions"])
            self.default_left[i, :m] = np.array(t["default_left"], dtype=bool)
            self.value[i, :m] = np.where(leaf, t["split_conditions"], 0.0)
        self.outputs = np.array(outputs)
        self.n_out = len(boosters)
        self.depth = int(self._depth(trees))
        self.base = np.array(self.base)
        # Flat node arrays for the walk: node j of tree i at i * n + j; the children as one table
        # indexed by [went right] * size + node.
        offset = (np.arange(len(trees)) * n)[:, None]
        self._root = offset[:, 0].copy()
        self._feature, self._threshold = self.feature.ravel(), self.threshold.ravel()
        self._child = np.concatenate([(self.left + offset).ravel(), (self.right + offset).ravel()])
        self._size = self._feature.size
        self._value = self.value.ravel()

    @staticmethod
    def _depth(trees) -> int:
        deepest = 0
        for t in trees:
            depth = np.zeros(len(t["left_children"]), dtype=int)
            for node, (a, b) in enumerate(zip(t["left_children"], t["right_children"])):
                if a >= 0:
                    depth[a] = depth[b] = depth[node] + 1
            deepest = max(deepest, int(depth.max()))
        return deepest

    def predict(self, x) -> np.ndarray:
        """The outputs for one feature vector ``x``."""
        x = np.asarray(x, dtype=np.float32)
        if np.isnan(x).any():
            return self._predict_missing(x)
        node = self._root
        for _ in range(self.depth):
            right = x[self._feature[node]] >= self._threshold[node]
            node = self._child[right * self._size + node]
        return self.base + np.bincount(self.outputs, weights=self._value[node], minlength=self.n_out)

    def _predict_missing(self, x) -> np.ndarray:
        rows, node = np.arange(self._root.size), np.zeros(self._root.size, dtype=np.intp)
        for _ in range(self.depth):
            v = x[self.feature[rows, node]]
            go_left = np.where(np.isnan(v), self.default_left[rows, node], v < self.threshold[rows, node])
            node = np.where(go_left, self.left[rows, node], self.right[rows, node])
        return self.base + np.bincount(self.outputs, weights=self.value[rows, node], minlength=self.n_out)

    def check(self, boosters, samples: np.ndarray, rtol: float = 1e-5) -> float:
        """The largest difference from XGBoost's own predictions at ``samples`` (relative to
        their size); raises ``ValueError`` above ``rtol``."""
        import xgboost

        d = xgboost.DMatrix(samples.astype(np.float32))
        theirs = np.column_stack([b.predict(d) for b in boosters]).astype(float)
        ours = np.array([self.predict(s) for s in samples])
        err = float(np.max(np.abs(ours - theirs) / np.maximum(1.0, np.abs(theirs))))
        if not err <= rtol:
            raise ValueError(f"the trees laid out as arrays disagree with XGBoost by {err:.1e}")
        return err
