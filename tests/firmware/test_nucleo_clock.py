"""The Nucleo-F446RE's clock tree, derived here from the board file's named constants.

Truth: the limits of the STM32F446xC/E datasheet (DS10693, table 17 "General operating
conditions", table 40 "Main PLL characteristics") and of RM0390 (3.4.1 table 5: flash wait
states; 6.3.2 RCC_PLLCFGR field ranges; 6.3.3 RCC_CFGR prescaler codes; 25.4.4 the baud rate),
applied to the constants parsed from ``firmware/arm/board_nucleo_f446.c``: the test derives
SYSCLK, HCLK, PCLK1/2, the timer clocks and the UART's baud error itself.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

BOARD = Path(__file__).resolve().parents[2] / "firmware" / "arm" / "board_nucleo_f446.c"
BOARD_H = BOARD.with_name("board.h")


def constants(path: Path) -> dict[str, int]:
    """Every ``#define NAME <integer>u`` of a C file."""
    found = re.findall(r"^#define (\w+) (0x[0-9A-Fa-f]+|\d+)u?\b", path.read_text(), re.M)
    return {name: int(value, 0) for name, value in found}


C = constants(BOARD) | constants(BOARD_H)


def test_the_pll_runs_the_core_at_180_mhz_within_its_ranges() -> None:
    vco_in = C["HSI_HZ"] / C["PLL_M"]
    vco = vco_in * C["PLL_N"]
    sysclk = vco / C["PLL_P"]
    assert C["HSI_HZ"] == 16_000_000
    assert 2 <= C["PLL_M"] <= 63 and 50 <= C["PLL_N"] <= 432 and C["PLL_P"] in (2, 4, 6, 8)
    assert 2 <= C["PLL_Q"] <= 15 and 2 <= C["PLL_R"] <= 7
    assert 0.95e6 <= vco_in <= 2.1e6  # DS10693 table 40 (RM0390: 1-2 MHz, 2 MHz for less jitter)
    assert 100e6 <= vco <= 432e6
    assert sysclk == 180e6


def test_the_buses_stay_within_the_datasheet() -> None:
    hclk = C["HSI_HZ"] / C["PLL_M"] * C["PLL_N"] / C["PLL_P"] / C["AHB_DIV"]
    pclk1, pclk2 = hclk / C["APB1_DIV"], hclk / C["APB2_DIV"]
    assert (hclk, pclk1, pclk2) == (180e6, 45e6, 90e6)
    assert hclk <= 180e6 and pclk1 <= 45e6 and pclk2 <= 90e6  # DS10693 table 17, over-drive
    # RCC_CFGR codes: HPRE 0xxx = /1; PPRE 0xx = /1, 1xx = /2^(xx + 1)
    assert C["HPRE_CODE"] < 8 and C["AHB_DIV"] == 1
    for code, div in ((C["PPRE1_CODE"], C["APB1_DIV"]), (C["PPRE2_CODE"], C["APB2_DIV"])):
        assert (1 if code < 4 else 2 ** (code - 3)) == div


def test_flash_wait_states_fit_hclk() -> None:
    hclk = C["HSI_HZ"] / C["PLL_M"] * C["PLL_N"] / C["PLL_P"] / C["AHB_DIV"]
    # RM0390 table 5, 2.7-3.6 V: WS wait states allow HCLK <= 30 MHz x (WS + 1)
    assert hclk <= 30e6 * (C["FLASH_WS"] + 1) and hclk > 30e6 * C["FLASH_WS"]


@pytest.mark.parametrize("baud", [115_200])
def test_uart_baud_error_and_timer_periods(baud: int) -> None:
    pclk1 = C["HSI_HZ"] // C["PLL_M"] * C["PLL_N"] // C["PLL_P"] // C["AHB_DIV"] // C["APB1_DIV"]
    brr = (pclk1 + baud // 2) // baud  # the board file's formula, 16x oversampling
    error = pclk1 / brr / baud - 1
    assert abs(error) < 0.005  # well inside the +-2 % an 8N1 receiver tolerates
    assert brr >> 4 < 4096  # DIV_Mantissa holds 12 bits
    timclk = pclk1 * (1 if C["APB1_DIV"] == 1 else 2)  # RM0390 6.2: x2 when APB1 is divided
    psc = timclk // C["TIM_TICK_HZ"] - 1
    assert (psc + 1) * C["TIM_TICK_HZ"] == timclk and psc < 65536
    for rate in (C["FW_STEP_HZ"], C["FW_CONTROL_HZ"]):
        arr = C["TIM_TICK_HZ"] // rate - 1
        assert (arr + 1) * rate == C["TIM_TICK_HZ"] and arr < 65536  # TIM3 is 16 bits
    print(f"PCLK1 {pclk1 / 1e6:g} MHz, BRR {brr}, baud error {error * 100:+.3f} %")
