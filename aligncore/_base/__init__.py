"""The base layer: what every other package of aligncore stands on; it imports nothing of aligncore.

* :mod:`.validate`: checks at the points where values enter the library (each error names the field and
  the value).
* :mod:`.arrays`: host values (numbers, lists, NumPy arrays) as JAX arrays without a one-operation program each.
* :mod:`.prng`: the draws of every run (JAX's threefry2x32 bits, written out so that they compile fast).

Private: the packages above it (``physics``, ``filter``, ``studies``, ``io``, ``cli``) and ``optimize``
import these modules; the public API does not export them.
"""
