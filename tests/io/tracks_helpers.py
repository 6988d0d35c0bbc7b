"""Helpers for the track-bridge tests: upstream Open Drone ID vectors, MAVLink bytes, processes."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypedDict

import zenoh
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from swarm_ca.io.bus_config import BusConfig, to_zenoh_config
from swarm_ca.io.keys import Category, track_key
from swarm_ca.io.messages import TrackReport, decode
from swarm_ca.io.tracks.odid import Location

M = mavlink
T0_NS = 1_700_000_000_000_000_000
ALL_FLAGS = (
    M.ADSB_FLAGS_VALID_COORDS
    | M.ADSB_FLAGS_VALID_ALTITUDE
    | M.ADSB_FLAGS_VALID_HEADING
    | M.ADSB_FLAGS_VALID_VELOCITY
    | M.ADSB_FLAGS_VALID_CALLSIGN
    | M.ADSB_FLAGS_VERTICAL_VELOCITY_VALID
)

# ---------------------------------------------------------------------- Open Drone ID vectors
# opendroneid-core-c, test/unit_odid_wifi_beacon.cpp (commit beb5639), `expectedBuffer`
# indices 68..97, transcribed: the message pack header of the Wi-Fi beacon (type 0xF,
# version 2, message size 0x19, 3 messages), the whole Basic ID (serial number, hybrid lift,
# "USS-Enterprise") and the first two bytes of the Location (airborne, flags 0).
BEACON_EXPECTED_PACK_PREFIX = bytes(
    [0xF2, 0x19, 0x03, 0x02, 0x14]
    + list(b"USS-Enterprise")
    + [0x00] * 6
    + [0x00, 0x00, 0x00]
    + [0x12, 0x20]
)
# The same test's whole pack (beacon frame bytes 68..145), as the library at beb5639 builds it
# from the test's `testData` (odid_wifi_build_message_pack_beacon_frame); its first 30 bytes
# are BEACON_EXPECTED_PACK_PREFIX.
BEACON_PACK = bytes.fromhex(
    "f2190302145553532d456e7465727072697365000000000000000000122000f87c0000000000000000d007d0"
    "07d00700000000000042000000000000000000000000d007d00700d0077856341200"
)
# opendroneid-core-c, test/test_inout.c (commit beb5639): the messages the library's encoders
# make from that test's input structures, and the 7-message pack (Basic ID, Location, two
# Authentication pages, Self ID, System, Operator ID) it builds of them.
INOUT_BASIC_ID = bytes.fromhex("02223132333435363738393031323334353637383930000000")
INOUT_LOCATION = bytes.fromhex("122624160a42bf241b6ed1b4b69808ac0870086b53150e0200")
INOUT_SELF_ID = bytes.fromhex("320044726f6e65735255533a205265616c2045737461746500")
INOUT_SYSTEM = bytes.fromhex("4204a6bf241bd2d1b4b62300073109230824f907003fab0100")
INOUT_OPERATOR_ID = bytes.fromhex("52003938373635343332313030313233343536373839000000")
INOUT_PACK = bytes.fromhex(
    "f2190702223132333435363738393031323334353637383930000000122624160a42bf241b6ed1b4b69808ac"
    "0870086b53150e020022100128003fab01313233343536373839303132333435363722113132333435363738"
    "393031323334353637383930313233320044726f6e65735255533a205265616c20457374617465004204a6bf"
    "241bd2d1b4b62300073109230824f907003fab01005200393837363534333231303031323334353637383900"
    "0000"
)

# Random Location inputs over the whole valid domain (with the invalid markers mixed in) and
# the 25 bytes libopendroneid's encodeLocationMessage (commit beb5639, gcc 12, x86-64) makes of
# them. Fields: status direction speed_h speed_v lat lon alt_baro alt_geo height_type height
# horiz_acc vert_acc baro_acc speed_acc ts_acc timestamp_s.
C_LOCATION_VECTORS = [
    (
        "3 361 255 63 -26.088582815643669 152.46182960107075 "
        "-1000 -1000 1 9597.88965 6 0 0 3 5 65535",
        "1237b5ff7ebc3273f038d4df5a00000000cb520603ffff0500",
    ),
    (
        "4 180.080246 250.439316 -44.3446426 18.531858226532052 19.868405871031996 "
        "5645.10889 18013.5898 1 24381.5684 11 1 4 2 3 3430.03711",
        "124700f9a8b6bc0b0b9badd70bea338b944bc61b42fc850300",
    ),
    (
        "0 83.7970734 13.7916212 14.347847 41.566206157005496 -78.583906674098188 "
        "30809.7656 20443.9824 0 8640.15723 1 5 1 3 4 710.780151",
        "120054371cee7fc618250c29d183f887a7504b5113c41b0400",
    ),
    (
        "2 254.856186 86.3994522 -49.0386848 -42.6377002115537 15.341976487702681 "
        "21438.6719 24608.0977 0 20074.1504 8 2 2 2 8 1557.5647",
        "12234b1e9ed60096e6f5ff24094daf10c8a4a42822d83c0800",
    ),
    (
        "4 236.537613 12.2968779 53.0063629 78.976860898070441 -173.11061504907468 "
        "18067.3809 28056.1699 1 17298.4961 6 0 3 4 2 220.879303",
        "124639316aa1e9122f9a6ad198f69400e3f48e0634a1080200",
    ),
    (
        "2 151.682281 42.1755257 -54.6404266 83.51213310543082 126.23992109030485 "
        "26552.8945 8213.19434 1 9726.57324 8 6 6 2 5 1755.64465",
        "122498a993b3f0c631ebae3e4b41d7fa47cd53686294440500",
    ),
    (
        "3 66.9598541 105.551834 -45.9048996 -53.07537854792335 178.93761103923322 "
        "-458.133484 15989.0547 0 11514.1875 11 5 6 0 4 959.146912",
        "12314338a507575de06eb6a76a3b04ba84c4615b6077250400",
    ),
    (
        "3 123.301483 82.8298492 45.8015594 -55.229301184988259 -120.00904996879819 "
        "-1000 3932.69189 0 15187 3 6 4 2 0 982.102966",
        "12317b195b6cad14df7c1278b800008926767e63425d260000",
    ),
    (
        "0 257.612488 174.912857 54.1321182 75.730862443210015 66.601819007937706 "
        "30230.248 13391.4775 1 9976.93457 9 0 1 2 13 257.855225",
        "12074e946cd09c232d8ea1b227fcf36e70c1550912130a0d00",
    ),
    (
        "2 314.957184 101.040871 -49.5253143 -77.750713102403424 23.057670408421018 "
        "7229.17773 -1000 0 901.978394 3 5 4 1 7 417.522003",
        "122387329dc52ea8d14052be0d4a400000db0e53414f100700",
    ),
    (
        "3 361 99.7086182 37.6878738 34.536704283457581 -67.357926521151285 "
        "15021.3262 20133.6172 1 22901.5254 7 6 6 1 10 2223.21509",
        "1237b5304b03e29514fffed9d72a7d1ba5bbba6761d8560a00",
    ),
    (
        "3 54.3259392 255 -0.937347412 -44.24723567173222 -89.457229817964716 "
        "17365.9336 25811.3887 0 9338.89355 2 0 0 1 6 500.713226",
        "123136ffff5b68a0e5f6e8adca7b8f76d1c55002018f130600",
    ),
    (
        "0 194.18335 135.071487 63 25.084895005023512 -96.743250450465482 "
        "26660.6621 3204.07178 0 18537.4141 1 0 6 2 5 395.139191",
        "12030e5f7eb6a6f30ec72656c619d8d820a29801626f0f0500",
    ),
    (
        "0 179.315689 66.2743988 -55.4390221 45.41060527572904 4.3826270216995056 "
        "19099.6973 17694.2598 0 29438.5918 8 4 3 0 3 65535",
        "1201b30392c51b111b5ebc9c02079d0c92cded4830ffff0300",
    ),
    (
        "4 0.598252833 44.1889267 -54.3395844 25.384021492388115 -34.17485915784485 "
        "-1000 28684.957 1 8217.3418 12 2 3 1 0 2803.66748",
        "124401b194574b210f9054a1eb0000e9e702482c31856d0000",
    ),
    (
        "3 46.9552498 70.4007187 -54.2266808 -56.998376281465582 -169.49635985749603 "
        "17836.791 25107.3691 1 18322.4082 9 5 5 0 0 267.879547",
        "12352f0994edbc06de71e8f89a2993f6cbf4965950770a0000",
    ),
    (
        "4 77.1748581 63.1079178 25.9666443 63.971450931379309 55.181485989681221 "
        "19162.998 19470.4902 1 2850.37085 10 6 5 3 3 2202.43872",
        "12444dfc33cd442126cc06e420859dec9f141e6a5308560300",
    ),
    (
        "1 45.986824 171.485672 -45.1974945 -61.754769213383447 -90.238104849233338 "
        "29547.498 23792.1191 1 20558.459 5 2 6 1 0 1521.5791",
        "12152e90a654f830db08c236caa6eeb0c16ca82561703b0000",
    ),
    (
        "2 216.594666 33.5786171 -51.3895226 -44.111929793894262 89.065640712653135 "
        "22274.3516 -1000 1 27340.9512 12 0 4 4 15 1031.276",
        "122625869abe0db5e597561635d4b5000069dd0c4449280f00",
    ),
    (
        "2 86.4527664 244.319519 46.0602417 -18.528385855503558 -104.29894590950522 "
        "25335.3535 4035.43115 1 14126.3135 8 1 2 4 10 2373.53857",
        "122556f15cedcaf4f46d3ed5c1becd56272c761824b75c0a00",
    ),
    (
        "3 361 72.0599747 36.131813 -38.107416745325274 13.807965998448395 "
        "16654.8066 31720.9648 0 12228.2559 9 2 1 3 11 1313.43518",
        "1233b50b48094549e9aced3a08ed89a1ff586729134e330b00",
    ),
    (
        "2 123.112137 82.8308868 -18.3733253 43.02768518823558 12.983724844168734 "
        "-1000 4096.37793 0 18181.0234 11 2 3 2 8 2143.68262",
        "12217b19dcf480a519c028bd070000d027da952b32bd530800",
    ),
    (
        "0 8.90848923 255 46.982254 -35.187421350361511 -67.306343953733489 "
        "12672.0615 26632.9785 0 3754.92188 0 2 0 2 3 850.927368",
        "120109ff5d5ad306ebf0dde1d7d06ae1d7252520023d210300",
    ),
    (
        "2 178.939529 147.044708 -60.0146599 62.798802895843409 -65.739751833369837 "
        "17090.1738 -855.373413 1 3503.69678 2 0 5 0 6 2327.79199",
        "1225b36f883d566e25f2e8d0d8548d21012f230250ee5a0600",
    ),
    (
        "0 326.282867 133.60788 63 -37.255294447417981 -101.02346293675875 "
        "29891.3203 3467.21338 0 1878.74146 4 0 1 2 2 1651.53369",
        "1203925d7e104bcbe9fb0ac9c356f1e6227d16041283400200",
    ),
    (
        "1 114.11496 9.434268 -10.5456314 -60.14371771837758 -52.381496649413123 "
        "30687.1973 4579.71436 0 2423.39526 3 1 6 4 11 2888.01245",
        "12107226eb07cc26dcca37c7e08ef7972bbe1a1364d0700b00",
    ),
    (
        "2 148.359589 83.3237686 6.04794312 23.668062935428722 -82.632091316688843 "
        "21449.1562 4324.26953 1 1242.60522 11 2 5 4 12 65535",
        "1225941a0cb5751b0eef57bfce62af982985112b54ffff0c00",
    ),
    (
        "2 36.9561539 19.4695206 11.2909927 -41.665641093470924 -24.814033342904423 "
        "17287.1387 -1000 1 31625.6738 9 3 1 1 5 452.208527",
        "1224254e16e5532ae7d3ad35f1de8e0000e3fe3911aa110500",
    ),
    (
        "0 271.311157 136.716187 55.5680389 -35.565162545798891 -119.08343405420121 "
        "-1000 6162.8374 1 9868.94531 2 3 2 0 3 299.185791",
        "12075b616fd72fcdea5b4f05b90000f537e9543220b00b0300",
    ),
    (
        "3 3.31916428 47.2302818 -28.0645866 18.049736687936687 -16.456548160154625 "
        "22092.7266 4189.19336 1 21950.9004 9 6 6 1 2 1605.14966",
        "123403bdc8d72bc20a16ee30f669b48a284db36961b33e0200",
    ),
    (
        "3 361 95.4172211 59.9661942 -52.624456045508595 63.973700927558241 "
        "4007.23584 12966.7441 1 14876.1816 8 5 1 2 4 3114.1958",
        "1237b52a773025a2e0b19c21261e271d6d087c5812a6790400",
    ),
    (
        "0 202.868195 12.9203482 16.3120728 -60.516165322864502 1.8377509628598148 "
        "10019.5088 9556.47949 1 202.908813 1 6 4 0 11 2890.24829",
        "12061734204bf7eddb266b18011756785265096140e6700b00",
    ),
    (
        "1 186.799164 199.953659 -31.0804081 -54.613563141139949 158.1322098980342 "
        "21137.3711 27239.5586 1 21240.7012 12 5 2 1 8 710.635925",
        "121707b6c2b1a172df730f415ef2ac9fdcc1ad5c21c21b0800",
    ),
    (
        "3 43.7706566 255 40.7895355 65.63261304778635 45.608407755200005 "
        "4414.55762 5120.6001 0 5617.46631 8 3 6 0 15 1302.37463",
        "12312cff51f2bd1e276e4a2f1b4d2ad12fb2333860e0320f00",
    ),
    (
        "1 75.3564224 37.6838799 -12.0109863 -16.935352267201694 -148.51008814224511 "
        "1579.66943 7772.87012 0 23820.3711 12 2 6 2 7 2859.80615",
        "12104b97e8cddee7f5af287ba727148944e8c12c62b66f0700",
    ),
    (
        "2 327.349548 158.48381 6.63247681 6.4789669478679883 103.88886565523637 "
        "-1000 23257.0078 0 31457.2656 3 5 1 0 10 3280.41724",
        "1223937e0da59cdc03d12eec3d000082bd92fd531024800a00",
    ),
    (
        "1 2.69353843 15.1133461 63 43.047760516893021 -31.177166035015688 "
        "3814.03223 -1000 1 21318.8496 10 5 1 3 3 1871.62146",
        "1214033c7e2591a819f4bd6aed9c2500005dae5a131c490300",
    ),
    (
        "2 348.023621 53.0764427 -53.0561676 16.212728613155306 94.408054907996245 "
        "18926.6348 11407.4434 0 4537.85938 1 6 5 0 5 269.586517",
        "1222a8d496b6dda909a5864538ad9bee60432b6150880a0500",
    ),
    (
        "2 32.7329063 20.9418602 48.2743607 59.414213360014486 -1.5249750490882263 "
        "186.97644 20232.0176 0 21753.002 11 4 3 0 9 836.297852",
        "1220215460b6e36923aa4e17ff4509e0a5c2b14b30ab200900",
    ),
    (
        "2 157.464935 77.4019928 56.1043091 -54.063502086356053 148.51965289959668 "
        "9849.48145 22008.2969 1 21946.6934 2 4 4 3 2 65535",
        "12259d12707390c6dff14c8658c254c0b345b34243ffff0200",
    ),
]


def location_from_row(fields: str) -> Location:
    """The Location record of one C_LOCATION_VECTORS row."""
    v = fields.split()
    return Location(
        status=int(v[0]),
        direction_deg=float(v[1]),
        speed_horizontal_mps=float(v[2]),
        speed_vertical_mps=float(v[3]),
        lat_deg=float(v[4]),
        lon_deg=float(v[5]),
        alt_pressure_m=float(v[6]),
        alt_geodetic_m=float(v[7]),
        height_type=int(v[8]),
        height_m=float(v[9]),
        horizontal_accuracy=int(v[10]),
        vertical_accuracy=int(v[11]),
        baro_accuracy=int(v[12]),
        speed_accuracy=int(v[13]),
        timestamp_accuracy=int(v[14]),
        timestamp_s=float(v[15]),
    )


# ---------------------------------------------------------------------- MAVLink


class AdsbFields(TypedDict, total=False):
    """The keyword arguments of :func:`adsb_bytes`, for tests that parametrize them."""

    icao: int
    lat_e7: int
    lon_e7: int
    altitude_type: int
    altitude_mm: int
    heading_cdeg: int
    hor_velocity_cms: int
    ver_velocity_cms: int
    tslc_s: int
    flags: int
    system_id: int
    callsign: bytes


def adsb_bytes(
    *,
    icao: int = 0xA1B2C3,
    lat_e7: int = 350_100_000,
    lon_e7: int = -1_169_900_000,
    altitude_type: int = M.ADSB_ALTITUDE_TYPE_GEOMETRIC,
    altitude_mm: int = 650_000,
    heading_cdeg: int = 9_000,
    hor_velocity_cms: int = 2_000,
    ver_velocity_cms: int = 150,
    tslc_s: int = 0,
    flags: int = ALL_FLAGS,
    system_id: int = 1,
    callsign: bytes = b"N123AB",
) -> bytes:
    """One ADSB_VEHICLE as MAVLink 2 bytes, packed by pymavlink (fields in MAVLink units)."""
    packer = M.MAVLink(None, srcSystem=system_id, srcComponent=1)
    msg = packer.adsb_vehicle_encode(
        icao,
        lat_e7,
        lon_e7,
        altitude_type,
        altitude_mm,
        heading_cdeg,
        hor_velocity_cms,
        ver_velocity_cms,
        callsign.ljust(9, b"\x00"),
        M.ADSB_EMITTER_TYPE_LIGHT,
        tslc_s,
        flags,
        1200,
    )
    data: bytes = msg.pack(packer)
    return data


# ---------------------------------------------------------------------- processes

FAST_OPEN = (("scouting/delay", "0"),)


class Process:
    """``python -m swarm_ca ARGS`` (or any argv): start, wait for a line, stop by PID."""

    def __init__(self, argv: Sequence[str], *, log: Path) -> None:
        self.argv = list(argv)
        self.log = log
        self.popen: subprocess.Popen[str] | None = None
        self.lines: list[str] = []

    def start(self, *, until: str, timeout_s: float = 15.0) -> str:
        """Start and return the first stdout line containing ``until``."""
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._err = self.log.open("w")
        self.popen = subprocess.Popen(
            self.argv, stdout=subprocess.PIPE, stderr=self._err, text=True, env=env
        )
        return self.wait_line(until, timeout_s=timeout_s)

    def wait_line(self, text: str, *, timeout_s: float) -> str:
        assert self.popen is not None
        assert self.popen.stdout is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.popen.stdout], [], [], 0.05)
            if ready:
                line = self.popen.stdout.readline()
                if line:
                    self.lines.append(line.rstrip())
                    if text in line:
                        return line.rstrip()
                    continue
            if self.popen.poll() is not None:
                break
        self.stop()
        raise RuntimeError(f"{self.argv} gave no {text!r}: {self.lines} {self.stderr()}")

    def stop(self, *, timeout_s: float = 5.0) -> int | None:
        """SIGTERM (SIGKILL if it lingers) this process by PID; its exit status."""
        if self.popen is None:
            return None
        if self.popen.poll() is None:
            os.kill(self.popen.pid, signal.SIGTERM)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                os.kill(self.popen.pid, signal.SIGKILL)
                self.popen.wait(timeout_s)
        if self.popen.stdout is not None:
            self.lines.extend(line.rstrip() for line in self.popen.stdout.readlines())
            self.popen.stdout.close()
        self._err.close()
        return self.popen.returncode

    def stderr(self) -> str:
        return self.log.read_text() if self.log.exists() else ""


def swarm_ca(*args: str) -> list[str]:
    return [sys.executable, "-m", "swarm_ca", *args]


class TrackSubscriber:
    """A Zenoh client of the router that decodes every TrackReport of one sensor."""

    def __init__(self, endpoint: str, *, fleet: str, sensor_id: int) -> None:
        self.sensor_id = sensor_id
        self._lock = threading.Lock()
        self._payloads: list[bytes] = []
        config = BusConfig(mode="client", connect=(endpoint,), overrides=FAST_OPEN)
        self.session = zenoh.open(to_zenoh_config(config))
        self._sub = self.session.declare_subscriber(track_key(fleet, sensor_id), self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        with self._lock:
            self._payloads.append(sample.payload.to_bytes())

    def reports(self) -> list[TrackReport]:
        with self._lock:
            payloads = list(self._payloads)
        out = []
        for payload in payloads:
            message = decode(payload, category=Category.TRACK, key_id=self.sensor_id)
            assert isinstance(message, TrackReport)
            out.append(message)
        return out

    def wait(self, predicate: Any, *, timeout_s: float) -> list[TrackReport]:
        """Reports received until ``predicate(reports)`` holds; AssertionError at timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            reports = self.reports()
            if predicate(reports):
                return reports
            time.sleep(0.05)
        raise AssertionError(f"condition not met within {timeout_s} s: {self.reports()[-3:]}")

    def close(self) -> None:
        self.session.close()
