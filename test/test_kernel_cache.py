# Copyright 2026 The wheelflat_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""numba's cached kernels are dropped when any kernel source changes."""

from wheelflat_ros import kernel_cache


def _tree(root):
    for folder in kernel_cache.KERNEL_FOLDERS:
        (root / folder / '__pycache__').mkdir(parents=True)
        (root / folder / 'kernel.py').write_text('x = 1\n')
        (root / folder / '__pycache__' / 'kernel.f-1.py312.nbi').write_bytes(b'index')
        (root / folder / '__pycache__' / 'kernel.f-1.py312.1.nbc').write_bytes(b'code')
    (root / '__pycache__').mkdir()


def _cached(root):
    return sorted(p.name for folder in kernel_cache.KERNEL_FOLDERS
                  for p in (root / folder / '__pycache__').iterdir())


def test_cache_survives_unchanged_sources_and_goes_when_one_changes(tmp_path):
    _tree(tmp_path)
    assert kernel_cache.sync(tmp_path)                # no stamp yet: start clean
    assert _cached(tmp_path) == []
    (tmp_path / 'solver' / '__pycache__' / 'kernel.f-1.py312.nbi').write_bytes(b'index')
    assert not kernel_cache.sync(tmp_path)            # same sources: keep the cache
    assert _cached(tmp_path) == ['kernel.f-1.py312.nbi']
    (tmp_path / 'model' / 'kernel.py').write_text('x = 2\n')   # a callee in another file
    assert kernel_cache.sync(tmp_path)
    assert _cached(tmp_path) == []
    assert not kernel_cache.sync(tmp_path)


def test_the_package_stamp_matches_its_sources():
    # importing the package ran sync(): the stamp describes these sources
    stamp = kernel_cache.PACKAGE / kernel_cache.STAMP
    assert stamp.read_text().strip() == kernel_cache.sources_digest()
