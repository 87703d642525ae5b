//! The C API's contract from Rust: NULL pointers, wrong sizes, the streaming queue,
//! reports, versions. (The C side is tests/c_program.rs.)

use sibap_capi::*;
use std::ffi::CStr;
use std::ptr::{null, null_mut};

fn cstr(p: *const std::ffi::c_char) -> String {
    assert!(!p.is_null());
    unsafe { CStr::from_ptr(p) }.to_str().unwrap().to_string()
}

#[test]
fn versions_and_names() {
    assert_eq!(cstr(sibap_version()), env!("CARGO_PKG_VERSION"));
    assert_eq!(cstr(sibap_spec_version()), sibap::conformance::SPEC_VERSION);
    assert_eq!(cstr(sibap_status_name(SIBAP_ERR_BUFFER_SIZE)), "BUFFER_SIZE");
    assert_eq!(cstr(sibap_status_name(99)), "UNKNOWN_STATUS");
    assert_eq!(cstr(sibap_error_code_name(4)), "BAD_CRC");
    assert!(sibap_error_code_name(0).is_null() && sibap_error_code_name(250).is_null());
}

#[test]
fn whole_and_into_decoding() {
    let bytes = sibap::doc_example_file();
    let want = sibap::decode(&bytes, Default::default()).unwrap().frames;
    let mut err = SibapError::new();
    let mut d: *mut SibapDecoded = null_mut();
    assert_eq!(unsafe { sibap_decode(bytes.as_ptr(), bytes.len(), &mut d, &mut err) }, SIBAP_OK);
    let dd = unsafe { &*d };
    assert_eq!(unsafe { std::slice::from_raw_parts(dd.frames, dd.value_count) }, &want[..]);
    assert_eq!((dd.header.frame_count, dd.header.source_dofs, dd.header.value_count), (3, 2, 6));
    unsafe { sibap_free_decoded(d) };
    unsafe { sibap_free_decoded(null_mut()) };

    let mut h = SibapHeader::default();
    assert_eq!(unsafe { sibap_read_header(bytes.as_ptr(), bytes.len(), &mut h, &mut err) }, SIBAP_OK);
    let mut out = vec![0f32; h.value_count as usize];
    assert_eq!(unsafe { sibap_decode_into(bytes.as_ptr(), bytes.len(), out.as_mut_ptr(), out.len(), null_mut(), &mut err) }, SIBAP_OK);
    assert_eq!(out, want);
    // Wrong size: a buffer-size error naming the size needed.
    assert_eq!(unsafe { sibap_decode_into(bytes.as_ptr(), bytes.len(), out.as_mut_ptr(), 5, null_mut(), &mut err) }, SIBAP_ERR_BUFFER_SIZE);
    assert_eq!(err.status, SIBAP_ERR_BUFFER_SIZE);
    assert_eq!(error_code_name(&err), "BUFFER_SIZE");
    assert!(error_message(&err).contains("decodes to 6"), "{}", error_message(&err));
}

/// A compact file (SIB 1.5) through the whole-file functions and the streaming handle
/// (which decodes it at finish): the frames of the SIB file it was written from; its
/// faults with the compact reader's code and offset.
#[test]
fn compact_files_decode_whole_into_and_streamed() {
    let sib = sibap::doc_example_file();
    let want = sibap::decode(&sib, Default::default()).unwrap().frames;
    let file = sibap::SibFile::read(&sib, &Default::default()).unwrap();
    let bytes = sibap::compact::write(&file, sibap::compact::Streams::Smallest).unwrap().bytes;
    assert!(sibap::compact::is_compact(&bytes) && bytes.len() < sib.len());
    let mut err = SibapError::new();
    let mut d: *mut SibapDecoded = null_mut();
    assert_eq!(unsafe { sibap_decode(bytes.as_ptr(), bytes.len(), &mut d, &mut err) }, SIBAP_OK, "{}", error_message(&err));
    let dd = unsafe { &*d };
    let got = unsafe { std::slice::from_raw_parts(dd.frames, dd.value_count) };
    assert_eq!(got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    assert_eq!((dd.header.frame_count, dd.header.source_dofs, dd.header.value_count), (3, 2, 6));
    unsafe { sibap_free_decoded(d) };

    let mut h = SibapHeader::default();
    assert_eq!(unsafe { sibap_read_header(bytes.as_ptr(), bytes.len(), &mut h, &mut err) }, SIBAP_OK);
    assert_eq!((h.frame_count, h.source_dofs, h.value_count), (3, 2, 6));
    let mut out = vec![0f32; h.value_count as usize];
    assert_eq!(unsafe { sibap_decode_into(bytes.as_ptr(), bytes.len(), out.as_mut_ptr(), out.len(), null_mut(), &mut err) }, SIBAP_OK);
    assert_eq!(out, want);
    assert_eq!(unsafe { sibap_decode_into(bytes.as_ptr(), bytes.len(), out.as_mut_ptr(), 5, null_mut(), &mut err) }, SIBAP_ERR_BUFFER_SIZE);
    assert!(error_message(&err).contains("decodes to 6"), "{}", error_message(&err));

    // Validation: valid, as its expansion is.
    let mut report: *mut SibapReport = null_mut();
    assert_eq!(unsafe { sibap_validate(bytes.as_ptr(), bytes.len(), &mut report, &mut err) }, SIBAP_OK);
    assert_eq!(unsafe { sibap_report_valid(report) }, 1);
    unsafe { sibap_free_report(report) };

    // Streaming, byte by byte: nothing before the end (the CRC is there), then at
    // finish the header and every frame.
    let dec = sibap_decoder_new();
    for b in &bytes {
        assert_eq!(unsafe { sibap_decoder_feed(dec, b, 1, &mut err) }, SIBAP_OK);
    }
    assert_eq!(unsafe { sibap_decoder_header(dec, &mut h, &mut err) }, SIBAP_PENDING);
    assert_eq!(unsafe { sibap_decoder_frames_ready(dec) }, 0);
    assert_eq!(unsafe { sibap_decoder_finish(dec, &mut err) }, SIBAP_OK, "{}", error_message(&err));
    assert_eq!(unsafe { sibap_decoder_header(dec, &mut h, &mut err) }, SIBAP_OK);
    assert_eq!((h.frame_count, h.source_dofs), (3, 2));
    let mut pulled = vec![];
    let mut frame = [0f32; 2];
    let mut index = 0u32;
    while unsafe { sibap_decoder_next_frame(dec, frame.as_mut_ptr(), 2, &mut index, &mut err) } == SIBAP_OK {
        assert_eq!(index as usize, pulled.len() / 2);
        pulled.extend_from_slice(&frame);
    }
    assert_eq!(pulled, want);
    assert_eq!(unsafe { sibap_decoder_feed(dec, bytes.as_ptr(), 1, &mut err) }, SIBAP_ERR_STATE, "no byte after the end");
    unsafe { sibap_decoder_free(dec) };

    // A byte changed under the CRC: BAD_CRC at the CRC (spec 14.3), from every function.
    let mut bad = bytes.clone();
    bad[5] ^= 1;
    let crc_at = (bad.len() - 4) as u64;
    let e = sibap::compact::decode(&bad, Default::default()).unwrap_err();
    assert_eq!((e.code, e.offset), (sibap::ErrorCode::BadCrc, crc_at));
    assert_eq!(unsafe { sibap_decode(bad.as_ptr(), bad.len(), &mut d, &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert!(d.is_null());
    assert_eq!((error_code_name(&err), err.offset), ("BAD_CRC", crc_at));
    assert_eq!(unsafe { sibap_read_header(bad.as_ptr(), bad.len(), &mut h, &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert_eq!((error_code_name(&err), err.offset), ("BAD_CRC", crc_at));
    assert_eq!(unsafe { sibap_decode_into(bad.as_ptr(), bad.len(), out.as_mut_ptr(), out.len(), null_mut(), &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert_eq!((error_code_name(&err), err.offset), ("BAD_CRC", crc_at));
    assert_eq!(unsafe { sibap_validate(bad.as_ptr(), bad.len(), &mut report, &mut err) }, SIBAP_OK);
    assert_eq!(unsafe { sibap_report_valid(report) }, 0);
    let mut issue = SibapIssue { severity: -1, code: null(), offset: 0, message: null() };
    assert_eq!(unsafe { sibap_report_issue(report, 0, &mut issue, &mut err) }, SIBAP_OK);
    assert_eq!((cstr(issue.code), issue.offset), ("BAD_CRC".to_string(), crc_at));
    unsafe { sibap_free_report(report) };
    let dec = sibap_decoder_new();
    assert_eq!(unsafe { sibap_decoder_feed(dec, bad.as_ptr(), bad.len(), &mut err) }, SIBAP_OK);
    assert_eq!(unsafe { sibap_decoder_finish(dec, &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert_eq!((error_code_name(&err), err.offset), ("BAD_CRC", crc_at));
    assert_eq!(unsafe { sibap_decoder_finish(dec, &mut err) }, SIBAP_ERR_INVALID_FILE, "a failed decoder stays failed");
    assert_eq!(unsafe { sibap_decoder_feed(dec, bad.as_ptr(), 1, &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert_eq!((error_code_name(&err), err.offset), ("BAD_CRC", crc_at));
    unsafe { sibap_decoder_free(dec) };
}

#[test]
fn invalid_files_give_code_name_and_offset() {
    let mut bytes = sibap::doc_example_file();
    let last = bytes.len() - 1;
    bytes[last] ^= 0xFF; // DONE's CRC
    let mut err = SibapError::new();
    let mut d: *mut SibapDecoded = std::ptr::dangling_mut();
    assert_eq!(unsafe { sibap_decode(bytes.as_ptr(), bytes.len(), &mut d, &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert!(d.is_null(), "out is set to NULL on failure");
    let e = sibap::decode(&bytes, Default::default()).unwrap_err();
    assert_eq!((err.code, error_code_name(&err), err.offset), (e.code.number() as u32, e.code.name(), e.offset));
    assert_eq!(error_message(&err), e.message);
    // Success clears the struct.
    let good = sibap::doc_example_file();
    let mut h = SibapHeader::default();
    assert_eq!(unsafe { sibap_read_header(good.as_ptr(), good.len(), &mut h, &mut err) }, SIBAP_OK);
    assert_eq!((err.status, err.code, error_code_name(&err)), (0, 0, ""));
}

#[test]
fn null_pointers_are_refused_not_dereferenced() {
    let bytes = sibap::doc_example_file();
    let mut err = SibapError::new();
    let mut d: *mut SibapDecoded = null_mut();
    assert_eq!(unsafe { sibap_decode(null(), 10, &mut d, &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(error_code_name(&err), "NULL_ARGUMENT");
    assert_eq!(unsafe { sibap_decode(bytes.as_ptr(), bytes.len(), null_mut(), &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    // NULL with length 0 is an empty (truncated) file, and err may be NULL.
    assert_eq!(unsafe { sibap_decode(null(), 0, &mut d, null_mut()) }, SIBAP_ERR_INVALID_FILE);
    assert_eq!(unsafe { sibap_read_header(bytes.as_ptr(), bytes.len(), null_mut(), null_mut()) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(unsafe { sibap_decode_into(bytes.as_ptr(), bytes.len(), null_mut(), 6, null_mut(), &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(unsafe { sibap_decoder_feed(null_mut(), bytes.as_ptr(), bytes.len(), &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(unsafe { sibap_decoder_next_frame(null_mut(), null_mut(), 0, null_mut(), &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(unsafe { sibap_decoder_finish(null_mut(), &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(unsafe { sibap_decoder_frames_ready(null()) }, 0);
    assert_eq!(unsafe { sibap_validate(bytes.as_ptr(), bytes.len(), null_mut(), &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(unsafe { sibap_report_valid(null()) }, SIBAP_ERR_NULL_ARGUMENT);
    assert_eq!(unsafe { sibap_report_issue_count(null()) }, 0);
    assert_eq!(unsafe { sibap_report_issue(null(), 0, null_mut(), &mut err) }, SIBAP_ERR_NULL_ARGUMENT);
    unsafe { sibap_decoder_free(null_mut()) };
    unsafe { sibap_free_report(null_mut()) };
}

#[test]
fn streaming_byte_by_byte_queues_frames_for_pulling() {
    let bytes = sibap::doc_example_file();
    let want = sibap::decode(&bytes, Default::default()).unwrap().frames;
    let dec = sibap_decoder_new();
    let mut err = SibapError::new();
    let mut h = SibapHeader::default();
    assert_eq!(unsafe { sibap_decoder_header(dec, &mut h, &mut err) }, SIBAP_PENDING);
    let mut got = Vec::new();
    let mut frame = [0f32; 2];
    let mut index = 0u32;
    for b in &bytes {
        assert_eq!(unsafe { sibap_decoder_feed(dec, b, 1, &mut err) }, SIBAP_OK);
        // A too-small buffer leaves the frame queued.
        if unsafe { sibap_decoder_frames_ready(dec) } > 0 {
            assert_eq!(unsafe { sibap_decoder_next_frame(dec, frame.as_mut_ptr(), 1, null_mut(), &mut err) }, SIBAP_ERR_BUFFER_SIZE);
        }
        while unsafe { sibap_decoder_next_frame(dec, frame.as_mut_ptr(), 2, &mut index, &mut err) } == SIBAP_OK {
            assert_eq!(index as usize, got.len() / 2);
            got.extend_from_slice(&frame);
        }
    }
    assert_eq!(unsafe { sibap_decoder_header(dec, &mut h, &mut err) }, SIBAP_OK);
    assert_eq!(h.source_dofs, 2);
    assert_eq!(unsafe { sibap_decoder_finish(dec, &mut err) }, SIBAP_OK);
    assert_eq!(got, want);
    unsafe { sibap_decoder_free(dec) };

    // Truncated input: finish says TRUNCATED at the end of the bytes fed.
    let dec = sibap_decoder_new();
    assert_eq!(unsafe { sibap_decoder_feed(dec, bytes.as_ptr(), bytes.len() - 3, &mut err) }, SIBAP_OK);
    assert_eq!(unsafe { sibap_decoder_finish(dec, &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert_eq!((error_code_name(&err), err.offset), ("TRUNCATED", bytes.len() as u64 - 3));
    // The same error again on every later call.
    assert_eq!(unsafe { sibap_decoder_feed(dec, bytes.as_ptr(), 1, &mut err) }, SIBAP_ERR_INVALID_FILE);
    assert_eq!(error_code_name(&err), "TRUNCATED");
    unsafe { sibap_decoder_free(dec) };
}

#[test]
fn validation_reports_every_issue() {
    let mut bytes = sibap::doc_example_file();
    let want = sibap::validator::validate(&bytes);
    let mut err = SibapError::new();
    let mut r: *mut SibapReport = null_mut();
    assert_eq!(unsafe { sibap_validate(bytes.as_ptr(), bytes.len(), &mut r, &mut err) }, SIBAP_OK);
    assert_eq!(unsafe { sibap_report_valid(r) }, 1);
    assert_eq!(unsafe { sibap_report_issue_count(r) }, want.issues.len());
    unsafe { sibap_free_report(r) };

    let last = bytes.len() - 1;
    bytes[last] ^= 0xFF;
    let want = sibap::validator::validate(&bytes);
    assert_eq!(unsafe { sibap_validate(bytes.as_ptr(), bytes.len(), &mut r, &mut err) }, SIBAP_OK);
    assert_eq!(unsafe { sibap_report_valid(r) }, 0);
    let n = unsafe { sibap_report_issue_count(r) };
    assert_eq!(n, want.issues.len());
    assert!(n > 0);
    let (mut errors, mut warnings) = (0usize, 0usize);
    assert_eq!(unsafe { sibap_report_counts(r, &mut errors, &mut warnings, null_mut()) }, SIBAP_OK);
    assert_eq!((errors, warnings), (want.errors, want.warnings));
    for (i, w) in want.issues.iter().enumerate() {
        let mut issue = SibapIssue { severity: -1, code: null(), offset: 0, message: null() };
        assert_eq!(unsafe { sibap_report_issue(r, i, &mut issue, &mut err) }, SIBAP_OK);
        assert_eq!((cstr(issue.code), issue.offset, cstr(issue.message)), (w.code.clone(), w.offset, w.message.clone()));
        assert_eq!(issue.severity, w.severity as i32);
    }
    let mut issue = SibapIssue { severity: -1, code: null(), offset: 0, message: null() };
    assert_eq!(unsafe { sibap_report_issue(r, n, &mut issue, &mut err) }, SIBAP_ERR_BUFFER_SIZE);
    unsafe { sibap_free_report(r) };
}

#[test]
fn a_panic_is_caught_at_the_boundary() {
    let mut err = SibapError::new();
    let status = guard_for_tests(&mut err, || panic!("boom"));
    assert_eq!(status, SIBAP_ERR_PANIC);
    assert_eq!((err.status, error_code_name(&err)), (SIBAP_ERR_PANIC, "PANIC"));
    assert!(error_message(&err).contains("boom"), "{}", error_message(&err));
    // A long message is cut at a character boundary and NUL-terminated.
    let status = guard_for_tests(&mut err, || panic!("{}", "é".repeat(400)));
    assert_eq!(status, SIBAP_ERR_PANIC);
    assert!(error_message(&err).len() < SIBAP_MESSAGE_LEN && error_message(&err).ends_with('é'));
}
