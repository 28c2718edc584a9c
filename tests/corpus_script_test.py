"""Unit tests of scripts/corpus.py's pieces that need no network and no OpenCV: the Qt resource
bundle reader, the keep/exclude rules, the licence lookup in a Debian copyright file, the split
rules and the video frame sampling. Run by tests/corpus_manifest.rs (`python3 -m unittest`)."""
import os
import struct
import sys
import unittest
import zlib

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
import corpus  # noqa: E402


def rcc_bundle(files):
    """A version-2 Qt resource bundle holding `files` ({"dir/name": bytes}) under one folder level,
    the second file zlib-compressed, laid out as Qt's rcc writes it: header, data, names, tree."""
    names, data = bytearray(), bytearray()
    name_at = {}

    def name(n):
        if n not in name_at:
            name_at[n] = len(names)
            names.extend(struct.pack(">HI", len(n), 0) + n.encode("utf-16-be"))
        return name_at[n]

    folders = sorted({p.split("/")[0] for p in files})
    tree = [(name(""), 2, len(folders), 1)]  # the root folder, its children from entry 1
    leaves, first = [], 1 + len(folders)
    for folder in folders:
        members = sorted(p for p in files if p.split("/")[0] == folder)
        tree.append((name(folder), 2, len(members), first + len(leaves)))
        for k, p in enumerate(members):
            body = files[p]
            flags = 0
            if k == 1:
                body, flags = struct.pack(">I", len(body)) + zlib.compress(body), 1
            leaves.append((name(p.split("/")[1]), flags, len(data)))
            data.extend(struct.pack(">I", len(body)) + body)
    blob_tree = bytearray()
    for noff, flags, a, b in tree:
        blob_tree += struct.pack(">IHII", noff, flags, a, b) + bytes(8)
    for noff, flags, doff in leaves:
        blob_tree += struct.pack(">IHHHI", noff, flags, 0, 0, doff) + bytes(8)
    header = 20
    data_off, names_off = header, header + len(data)
    tree_off = names_off + len(names)
    return b"qres" + struct.pack(">4I", 2, tree_off, data_off, names_off) + bytes(data) + bytes(names) + bytes(blob_tree)


class RccTest(unittest.TestCase):
    def test_reads_plain_and_compressed_members_with_their_paths(self):
        files = {"img/a.webp": b"first picture", "img/b.webp": b"second picture" * 20,
                 "ui/c.png": b"an icon"}
        got = dict(corpus.rcc_members(rcc_bundle(files)))
        self.assertEqual(got, files)

    def test_refuses_what_is_not_a_bundle(self):
        with self.assertRaises(corpus.CorpusError):
            list(corpus.rcc_members(b"PK\x03\x04 a zip"))


class RulesTest(unittest.TestCase):
    PKG = {"exclude": [{"glob": ["*/paintings/*"], "reason": "a painting"},
                       {"glob": ["*/wall/*"], "reason": "another resolution", "unless": "*/wall/2560x1600.jpg"}],
           "keep": ["*/photos/*.jpg", "*/wall/*"], "otherwise": "an icon"}

    def test_first_exclusion_wins_then_keep_then_otherwise(self):
        self.assertEqual(corpus.select(self.PKG, "x/paintings/photos/a.jpg"), ("exclude", "a painting"))
        self.assertEqual(corpus.select(self.PKG, "x/photos/a.jpg"), ("keep", None))
        self.assertEqual(corpus.select(self.PKG, "x/icons/a.png"), ("exclude", "an icon"))

    def test_unless_spares_the_kept_resolution(self):
        self.assertEqual(corpus.select(self.PKG, "x/wall/2560x1600.jpg"), ("keep", None))
        self.assertEqual(corpus.select(self.PKG, "x/wall/640x480.jpg"), ("exclude", "another resolution"))


COPYRIGHT = """Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/

Files: *
Copyright: someone
License: GPL-2+

Files: nature/Aqua.jpg
Copyright: a photographer
License: CC-BY-SA-4.0

Files: 16.04/sunset_by_X.jpg
License: CC0-1.0
"""


class LicenceTest(unittest.TestCase):
    def setUp(self):
        self.stanzas = corpus.dep5_stanzas(COPYRIGHT)

    def test_the_last_matching_stanza_gives_the_licence(self):
        self.assertEqual(corpus.debian_licence(self.stanzas, "usr/share/backgrounds/mate/nature/Aqua.jpg"), "CC-BY-SA-4.0")
        self.assertEqual(corpus.debian_licence(self.stanzas, "usr/share/backgrounds/mate/nature/Dune.jpg"), "GPL-2+")

    def test_a_file_named_in_another_folder_is_found_by_name(self):
        self.assertEqual(corpus.debian_licence(self.stanzas, "usr/share/backgrounds/sunset_by_X.jpg"), "CC0-1.0")

    def test_wheel_metadata(self):
        self.assertEqual(corpus.metadata_licence("Name: x\nLicense: BSD\n"), "BSD")
        self.assertEqual(corpus.metadata_licence("License: Files: *\n  long text\nClassifier: License :: OSI Approved :: MIT License\n"),
                         "MIT License")


class SplitTest(unittest.TestCase):
    def test_photo_split_is_fixed_by_the_key_and_about_sixty_twenty_twenty(self):
        splits = [corpus.photo_split(f"pkg/photo{i}.jpg") for i in range(3000)]
        self.assertEqual(splits, [corpus.photo_split(f"pkg/photo{i}.jpg") for i in range(3000)])
        for name, share in (("train", 0.6), ("validation", 0.2), ("test", 0.2)):
            self.assertAlmostEqual(splits.count(name) / 3000, share, delta=0.04)

    def test_two_videos_go_to_train_and_test(self):
        self.assertEqual(sorted(corpus.video_splits(["a.mp4", "b.mp4"], {}).values()), ["test", "train"])

    def test_new_videos_fill_the_emptiest_split_and_leave_assigned_ones(self):
        out = corpus.video_splits(["c.mp4", "d.mp4", "e.mp4", "f.mp4"], {"a.mp4": "train", "b.mp4": "test"})
        self.assertNotIn("a.mp4", out)
        counts = [list(out.values()).count(s) + (s in ("train", "test")) for s in corpus.SPLIT_NAMES]
        self.assertEqual(counts, [2, 2, 2])


class SamplingTest(unittest.TestCase):
    VIDEO = {"frames": 100, "frames_excluded": [{"from": 0, "to": 9, "reason": "title"}]}

    def test_excluded_frames_are_never_sampled(self):
        self.assertEqual(corpus.usable_frames(self.VIDEO)[:2], [10, 11])
        self.assertEqual(len(corpus.usable_frames(self.VIDEO)), 90)

    def test_stride_and_even_spread_under_a_cap(self):
        self.assertEqual(corpus.sampled_frames(self.VIDEO, 3, None)[:3], [10, 13, 16])
        capped = corpus.sampled_frames(self.VIDEO, 3, 5)
        self.assertEqual(len(capped), 5)
        self.assertGreater(capped[-1], 80, "a capped video is sampled to its end, not cut short")


if __name__ == "__main__":
    unittest.main()
