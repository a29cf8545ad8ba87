<!-- 2-bit parity on the thesis's XOR network: the example task of examples/plugin (README.md) -->
<controller epochs='300'>
  <paritysystem bits='2' stopifoptimal='true'/>
  <senmp configs='24' offsetradius='0' offsetsigma='0.050'>
    <neuralnetwork format='1' biasnodes='0'>
      <layer id='in' size='2' type='input' function='linear' time='0'/>
      <layer id='hidden' size='2' function='threshold' time='2'/>
      <layer id='out' size='1' type='output' function='threshold' time='4'/>
      <connection from='in' to='hidden' function='forward' time='1'/>
      <connection from='hidden' to='out' function='forward' time='3'/>
      <interval id='forward' begin='0' end='4'/>
      <interval id='recurrent' begin='5' end='5'/>
    </neuralnetwork>
  </senmp>
</controller>
