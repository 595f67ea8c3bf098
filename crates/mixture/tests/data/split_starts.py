"""Data where the 2-means of G-means' split test, started as Hamerly & Elkan do (the centre
± sqrt(2λ/π) times the principal component), ends in a worse local optimum than the best of
several k-means++ starts (scikit-learn), with the Anderson–Darling statistic A*² of both splits.

Writes split_starts.csv (x,y rows, no header) and prints the reference values quoted in
tests/fixtures.rs::gmeans_split_starts_find_the_lower_inertia_split.
"""
import numpy as np
from scipy.stats import norm
from sklearn.cluster import KMeans

rng = np.random.default_rng(7)
# A long, flat cluster along x and a small tight one above its middle: the principal component
# is x, so the PCA start splits the long cluster in halves; the better split takes the small one.
long = np.column_stack([rng.normal(0, 5, 120), rng.normal(0, 0.5, 120)])
small = np.column_stack([rng.normal(0, 0.4, 25), rng.normal(9, 0.4, 25)])
X = np.vstack([long, small])
np.savetxt("split_starts.csv", X, delimiter=",", fmt="%.17g")


def a2_star(x):
    # A*² of the projections standardised with the sample mean and ddof=1 deviation, as in
    # scipy.stats.anderson's statistic with the Stephens (1974) small-sample correction.
    x = np.sort((x - x.mean()) / x.std(ddof=1))
    n = len(x)
    F = norm.cdf(x)
    i = np.arange(1, n + 1)
    a2 = -n - np.mean((2 * i - 1) * (np.log(F) + np.log1p(-F[::-1])))
    return a2 * (1 + 4 / n - 25 / n**2)


def split(km):
    c = km.cluster_centers_
    v = c[0] - c[1]
    return a2_star(X @ v / (v @ v)), sorted(np.bincount(km.labels_)), km.inertia_


c = X.mean(0)
cov = np.cov(X.T)
lam, vec = np.linalg.eigh(cov)
v = vec[:, -1]
m = v * np.sqrt(2 * lam[-1] / np.pi)
pca = KMeans(2, init=np.array([c + m, c - m]), n_init=1, tol=0, max_iter=1000).fit(X)
best = KMeans(2, n_init=20, random_state=0, tol=0, max_iter=1000).fit(X)
print("pca  A*2 %.6f sizes %s inertia %.6f" % split(pca))
print("best A*2 %.6f sizes %s inertia %.6f" % split(best))
