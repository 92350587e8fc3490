//! Take files: lossless round trip, recovery from truncation and corruption, one-line
//! errors for bad files, the recorder thread, and CSV export.

mod take_common;

use graspxr::take::{
    DEFAULT_CSV_RATE_HZ, Recorder, Take, TakeError, TakeOptions, TakeWriter, csv_columns,
    export_csv,
};
use std::time::Duration;
use take_common::*;

/// 2.5 s at 1500 Hz: two full one-second chunks and a half chunk.
const FRAMES: usize = 3750;

fn write_take(
    name: &str,
    frames: &[graspxr::record::TickRecord],
    compress: bool,
) -> std::path::PathBuf {
    let path = temp_path(name);
    let options = TakeOptions {
        chunk_frames: 0,
        compress,
    };
    let mut w = TakeWriter::create_with(&path, &header(), options).expect("create take");
    assert_eq!(w.chunk_frames(), 1500, "default chunk = rate_hz frames");
    for r in frames {
        w.append(r).expect("append");
    }
    let stats = w.finish().expect("finish");
    assert_eq!(stats.frames, frames.len() as u64);
    assert_eq!(stats.chunks as usize, frames.len().div_ceil(1500));
    assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());
    path
}

/// Byte offsets where each chunk ends, and its frame count, parsed from the documented
/// layout (docs/formats/take.md): header = 16 + json + 4 bytes; chunk = 24 + stored bytes.
fn chunk_ends(bytes: &[u8]) -> (usize, Vec<(usize, usize)>) {
    let le = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let header_end = 16 + le(12) + 4;
    let mut at = header_end;
    let mut ends = Vec::new();
    while at < bytes.len() {
        assert_eq!(&bytes[at..at + 4], b"CHNK");
        let (frames, stored) = (le(at + 4), le(at + 12));
        at += 24 + stored;
        ends.push((at, frames));
    }
    (header_end, ends)
}

#[test]
fn roundtrip_is_bit_identical_compressed_and_not() {
    let frames = records(FRAMES, 7);
    for compress in [true, false] {
        let path = write_take(&format!("roundtrip-{compress}.take"), &frames, compress);
        let take = Take::open(&path).expect("open");
        assert!(!take.truncated);
        assert_eq!(take.header, header());
        assert_eq!(take.frames.len(), FRAMES);
        for (a, b) in frames.iter().zip(&take.frames) {
            assert!(same(a, b), "tick {} differs after the round trip", a.tick);
        }
        let bytes = std::fs::metadata(&path).unwrap().len() as f64;
        println!(
            "compress={compress}: {:.0} bytes/s at 1500 Hz ({:.0} bytes/frame)",
            bytes / 2.5,
            bytes / FRAMES as f64
        );
    }
}

/// Not a pass/fail check: prints the file size per second of a plausible 1500 Hz take.
#[test]
fn bytes_per_second_of_a_plausible_take() {
    let frames: Vec<_> = (0..3000).map(smooth_record).collect();
    for compress in [true, false] {
        let path = temp_path(&format!("size-{compress}.take"));
        let options = TakeOptions {
            chunk_frames: 0,
            compress,
        };
        let mut w = TakeWriter::create_with(&path, &header(), options).unwrap();
        frames.iter().for_each(|r| w.append(r).unwrap());
        let stats = w.finish().unwrap();
        let back = Take::open(&path).unwrap();
        assert!(frames.iter().zip(&back.frames).all(|(a, b)| same(a, b)));
        println!(
            "plausible take, compress={compress}: {} bytes/s at 1500 Hz",
            stats.bytes / 2
        );
    }
}

#[test]
fn truncation_at_any_offset_recovers_complete_chunks() {
    let path = write_take("truncate.take", &records(FRAMES, 11), true);
    let bytes = std::fs::read(&path).unwrap();
    let (header_end, ends) = chunk_ends(&bytes);
    assert_eq!(
        ends.iter().map(|e| e.1).collect::<Vec<_>>(),
        [1500, 1500, 750, 0]
    );
    let mut offsets: Vec<usize> = (0..header_end + 2).collect();
    for &(end, _) in &ends {
        offsets.extend([end - 1, end, end + 1]);
    }
    let mut rng = Rng(99);
    offsets.extend((0..150).map(|_| (rng.u64() % bytes.len() as u64) as usize));
    offsets.retain(|&o| o < bytes.len());
    for off in offsets {
        let result = Take::read_from(&bytes[..off], "cut.take");
        if off < header_end {
            let e = result.expect_err("a cut header is an error");
            assert!(e.to_string().contains("cut.take"), "{e}");
            continue;
        }
        let take = result.unwrap_or_else(|e| panic!("offset {off}: {e}"));
        let expected: usize = ends.iter().filter(|e| e.0 <= off).map(|e| e.1).sum();
        assert_eq!(take.frames.len(), expected, "offset {off}");
        assert!(take.truncated, "offset {off} of {}", bytes.len());
    }
    // The same through the filesystem, for a cut in the middle of the second chunk.
    let cut = temp_path("truncate-file.take");
    std::fs::write(&cut, &bytes[..(ends[0].0 + ends[1].0) / 2]).unwrap();
    let take = Take::open(&cut).expect("open cut file");
    assert_eq!((take.frames.len(), take.truncated), (1500, true));
}

#[test]
fn flipped_bytes_are_caught_by_crc() {
    let path = write_take("flip.take", &records(FRAMES, 13), true);
    let bytes = std::fs::read(&path).unwrap();
    let (header_end, ends) = chunk_ends(&bytes);
    // A payload byte of the second chunk, then its frame-count field: chunk 1 survives.
    for at in [ends[0].0 + 24 + 100, ends[0].0 + 4] {
        let mut bad = bytes.clone();
        bad[at] ^= 0x10;
        let take = Take::read_from(&bad[..], "flip.take").expect("header intact");
        assert_eq!(
            (take.frames.len(), take.truncated),
            (1500, true),
            "flip at {at}"
        );
    }
    // A byte of the header JSON: nothing can be trusted, so it is an error.
    let mut bad = bytes.clone();
    bad[header_end - 10] ^= 0x01;
    let e = Take::read_from(&bad[..], "flip.take").unwrap_err();
    assert!(matches!(e, TakeError::CorruptHeader { .. }), "{e}");
}

#[test]
fn bad_files_give_one_line_errors_naming_the_file() {
    let json = br#"{"scene": 3"#;
    let mut garbage = b"GRSPTAKE".to_vec();
    garbage.extend(1u32.to_le_bytes());
    garbage.extend((json.len() as u32).to_le_bytes());
    garbage.extend(json);
    let crc = crc32fast::hash(&garbage[8..]);
    garbage.extend(crc.to_le_bytes());
    let mut future = std::fs::read(write_take("future.take", &records(10, 1), true)).unwrap();
    future[8] = 2;
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("empty.take", vec![], "not a graspxr take"),
        (
            "wrong-magic.take",
            b"PK\x03\x04 definitely a zip".to_vec(),
            "not a graspxr take",
        ),
        ("future.take", future, "newer than this graspxr"),
        ("garbage-json.take", garbage, "header JSON"),
    ];
    for (name, bytes, needle) in cases {
        let path = temp_path(name);
        std::fs::write(&path, bytes).unwrap();
        let msg = Take::open(&path).unwrap_err().to_string();
        println!("{msg}");
        assert!(msg.contains(name) && msg.contains(needle), "{msg}");
        assert!(!msg.contains('\n'), "one line: {msg}");
    }
    let missing = Take::open(temp_path("missing.take"))
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("missing.take") && !missing.contains('\n'),
        "{missing}"
    );
    // Takes are never overwritten.
    let existing = temp_path("exists.take");
    std::fs::write(&existing, b"x").unwrap();
    let e = TakeWriter::create(&existing, &header())
        .err()
        .expect("refuses to overwrite");
    assert!(matches!(e, TakeError::Exists { .. }), "{e}");
}

#[test]
fn recorder_thread_records_10000_pushed_frames_without_loss() {
    const N: usize = 10_000;
    let frames = records(N, 17);
    let path = temp_path("recorder.take");
    let (mut producer, consumer) = rtrb::RingBuffer::new(4096);
    let recorder = Recorder::spawn(&path, &header(), consumer).expect("spawn");
    // ~10 kHz, several times the loop's rate: the producer never finds the ring full.
    for (i, r) in frames.iter().enumerate() {
        producer
            .push(*r)
            .unwrap_or_else(|_| panic!("ring full at frame {i}"));
        if i % 20 == 19 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    let stats = recorder.stop().expect("stop");
    assert_eq!(stats.frames, N as u64);
    assert_eq!(stats.chunks, 7); // 6 full one-second chunks + 1000 frames
    let take = Take::open(&path).unwrap();
    assert!(!take.truncated);
    assert_eq!(take.frames.len(), N);
    assert!(frames.iter().zip(&take.frames).all(|(a, b)| same(a, b)));
}

#[test]
fn csv_resamples_nearest_previous_at_100_hz() {
    let frames = records(FRAMES, 19);
    let path = write_take("csv.take", &frames, true);
    let take = Take::open(&path).unwrap();
    let csv = temp_path("csv.csv");
    let rows = export_csv(&take, &csv, DEFAULT_CSV_RATE_HZ).expect("export");
    let duration = take.duration_s();
    assert!(
        rows.abs_diff((duration * 100.0).floor() as usize + 1) <= 1,
        "{rows} rows"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(head, csv_columns(&take));
    let mut expected: Vec<String> = ["time_s", "tick", "thumb_x", "thumb_y", "thumb_z"]
        .map(String::from)
        .to_vec();
    expected.extend(["index_x", "index_y", "index_z"].map(String::from));
    expected.extend(["x", "y", "z", "qx", "qy", "qz", "qw"].map(|a| format!("grasper_{a}")));
    expected.push("aperture".into());
    for (i, f) in take_common::finger_names().iter().enumerate() {
        let f = format!("f{i}_{f}");
        for q in ["ref", "compliant", "force"] {
            expected.extend(["x", "y", "z"].map(|a| format!("{f}_{q}_{a}")));
        }
        expected.extend(["force_mag", "in_contact", "contact_object"].map(|s| format!("{f}_{s}")));
    }
    for d in ["thumb", "index"] {
        expected.extend(["x", "y", "z"].map(|a| format!("device_{d}_f{a}")));
    }
    for o in ["o0_cube", "o1_mug_handle", "o2_table"] {
        expected.extend(["x", "y", "z", "qx", "qy", "qz", "qw"].map(|a| format!("{o}_{a}")));
    }
    assert_eq!(head, expected);
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let mut count = 0;
    for (k, line) in lines.enumerate() {
        let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(cells.len(), head.len());
        // 100 Hz rows on a 1500 Hz take: row k holds frame 15k exactly.
        let f = &frames[15 * k];
        assert_eq!(cells[col("tick")], f.tick as f64);
        assert_eq!(cells[col("thumb_y")], f.input.thumb.y);
        assert_eq!(cells[col("grasper_qw")], f.output.grasper.pose.rotation.w);
        assert_eq!(
            cells[col("f2_middle_compliant_z")],
            f.output.compliant[2].translation.z
        );
        let c = f.output.contacts[1];
        assert_eq!(
            cells[col("f1_index_in_contact")],
            if c.is_some() { 1.0 } else { 0.0 }
        );
        assert_eq!(
            cells[col("f1_index_contact_object")],
            c.map_or(-1.0, |c| c.object as f64)
        );
        assert_eq!(
            cells[col("f4_little_force_mag")],
            f.output.wrenches[4].force.length()
        );
        assert_eq!(cells[col("device_index_fz")], f.applied_forces[1].z);
        assert_eq!(cells[col("o1_mug_handle_qx")], f.objects[1].rotation.x);
        count += 1;
    }
    assert_eq!(count, rows);
}

#[test]
fn a_flush_puts_a_part_chunk_on_disk_and_the_take_goes_on() {
    // What `graspxr run` does when an arm faults: the frames so far are on disk at once (a
    // crash then loses nothing before the fault), and the take carries on recording.
    let frames = records(900, 11);
    let path = temp_path("flush.take");
    let mut w = TakeWriter::create(&path, &header()).expect("create take");
    for r in &frames[..700] {
        w.append(r).unwrap();
    }
    w.flush().unwrap();
    w.flush().unwrap(); // nothing buffered: no empty chunk
    // The file as a crash now would leave it.
    let crashed = temp_path("flush-crashed.take");
    std::fs::copy(&path, &crashed).unwrap();
    let early = Take::open(&crashed).expect("the flushed take loads");
    assert_eq!(early.frames.len(), 700, "every frame before the flush");
    assert!(frames.iter().zip(&early.frames).all(|(a, b)| same(a, b)));
    for r in &frames[700..] {
        w.append(r).unwrap();
    }
    let stats = w.finish().unwrap();
    assert_eq!((stats.frames, stats.chunks), (900, 2));
    let take = Take::open(&path).unwrap();
    assert!(!take.truncated);
    assert_eq!(take.frames.len(), 900);
    assert!(frames.iter().zip(&take.frames).all(|(a, b)| same(a, b)));
}
