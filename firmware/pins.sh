#!/bin/sh
# Pin setup for balltrack on a BeagleBone Black with cape-universal (config-pin):
#   P9_14 EHRPWM1A  pan servo      P9_21 EHRPWM0B  tilt servo
#   P9_24 UART1 TX  to UT390B RX   P9_26 UART1 RX  from UT390B TX (through a 3.3 V -> 2.7 V level shifter)
# Without cape-universal, load overlays in /boot/uEnv.txt instead (and do not also run this script:
# an overlay that claims a pin removes its config-pin helper), e.g.
#   uboot_overlay_addr4=/lib/firmware/BB-EHRPWM1-P9_14-P9_16.dtbo
#   uboot_overlay_addr5=/lib/firmware/BB-UART1-00A0.dtbo
# P9_21 also carries UART2 TX and SPI0 D0: do not load UART2 or SPI0 overlays.
set -e
config-pin P9_14 pwm
config-pin P9_21 pwm
config-pin P9_24 uart
config-pin P9_26 uart
