/* Boot code for QEMU's Arm MPS2 boards (mps2-an386: Cortex-M4F, mps2-an500: Cortex-M7):
 * the vector table at 0x0, the FPU enabled, then newlib's _start (crt0 clears .bss, opens
 * semihosting, calls main and exits with its status). Link with mps2.ld and
 * --specs=rdimon.specs; run with qemu-system-arm -M mps2-an386 -semihosting -kernel ELF. */
extern void _start(void);
extern unsigned long __stack_top;
void reset_handler(void);

void reset_handler(void) {
  volatile unsigned long* cpacr = (volatile unsigned long*)0xE000ED88;
  *cpacr |= 0xFUL << 20;  /* CP10 and CP11: full access to the FPU */
  __asm volatile("dsb\n isb");
  _start();
  for (;;) {}
}

static void hang(void) { for (;;) {} }

__attribute__((section(".vectors"), used))
static void (*const vectors[16])(void) = {
  (void (*)(void))&__stack_top, reset_handler, hang, hang, hang, hang, hang, 0, 0, 0, 0,
  hang, hang, 0, hang, hang,
};
